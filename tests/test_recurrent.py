"""The recurrent pilot: the GRU against numpy, padded batches against one flight at a time, gradients
through the scan against finite differences, flights that need memory learned, resume, and the
policy's state through flights."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from train_jax import recurrent

# Small images keep the tests quick; the encoder is the thesis network's (tests/test_model.py).
ARCH = recurrent.RecurrentArchitecture(height=48, width=64, filters=(4, 4, 4, 4), kernels=(3, 3, 3, 3), hidden=16)
APPLY = jax.jit(recurrent.apply)  # (one program a shape, as training compiles it)


def _sigmoid(v):
  return 1.0 / (1.0 + np.exp(-v))


def _numpy_gru(gru: dict, xs: np.ndarray) -> np.ndarray:
  """The GRU of the module docstring in float64 numpy, one step at a time: (T, n_in) -> (T, hidden)."""
  p = {k: np.asarray(v, np.float64) for k, v in gru.items()}
  h = np.zeros(p["U_z"].shape[0])
  out = []
  for x in xs:
    z = _sigmoid(x @ p["W_z"] + h @ p["U_z"] + p["b_z"])
    r = _sigmoid(x @ p["W_r"] + h @ p["U_r"] + p["b_r"])
    n = np.tanh(x @ p["W_n"] + (r * h) @ p["U_n"] + p["b_n"])
    h = (1 - z) * n + z * h
    out.append(h)
  return np.array(out)


def _random_gru(seed: int, n_in: int = 7, hidden: int = 5) -> dict:
  rng = np.random.default_rng(seed)
  gru = {}
  for g in recurrent.GATES:
    gru[f"W_{g}"] = jnp.asarray(rng.normal(0, 0.5, (n_in, hidden)), jnp.float32)
    gru[f"U_{g}"] = jnp.asarray(rng.normal(0, 0.5, (hidden, hidden)), jnp.float32)
    gru[f"b_{g}"] = jnp.asarray(rng.normal(0, 0.5, hidden), jnp.float32)
  return gru


def test_the_gru_step_equals_numpy_over_20_steps():
  gru = _random_gru(0)
  xs = np.random.default_rng(1).normal(0, 1, (20, 7)).astype(np.float32)
  h = jnp.zeros((1, 5))
  got = []
  for x in xs:
    h = recurrent.gru_cell(gru, h, jnp.asarray(x[None]))
    got.append(np.asarray(h[0]))
  want = _numpy_gru(gru, xs.astype(np.float64))
  np.testing.assert_allclose(np.array(got), want, atol=1e-5)
  assert np.abs(want[-1]).max() > 0.1  # a state that moved


def _flights(rng, lengths, arch=ARCH):
  """Random flights padded to the longest: images, sensors, prev commands, mask."""
  b, t = len(lengths), max(lengths)
  images = rng.integers(0, 256, (b, t, arch.height, arch.width), dtype=np.uint8)
  sensors = rng.normal(0, 1, (b, t, 3)).astype(np.float32)
  prev = rng.integers(-1, 5, (b, t, 2)).astype(np.int32)
  mask = np.arange(t)[None] < np.array(lengths)[:, None]
  return images, sensors, prev, mask


def test_a_padded_batch_equals_each_flight_alone_and_step_by_step():
  params = recurrent.init(jax.random.PRNGKey(0), ARCH)
  step = jax.jit(recurrent.step)
  lengths = [6, 2, 4]
  images, sensors, prev, mask = _flights(np.random.default_rng(2), lengths)
  batch = np.asarray(APPLY(params, images, sensors, prev, mask))
  for i, n in enumerate(lengths):
    alone = np.asarray(APPLY(params, images[i:i + 1, :n], sensors[i:i + 1, :n], prev[i:i + 1, :n],
                                       mask[i:i + 1, :n]))[0]
    np.testing.assert_allclose(batch[i, :n], alone, atol=1e-5)
    h = recurrent.initial_state(params, 1)
    for t in range(n if i == 0 else 0):  # the policy's one step per command
      logits, h = step(params, h, images[i:i + 1, t], sensors[i:i + 1, t], prev[i:i + 1, t])
      np.testing.assert_allclose(np.asarray(logits)[0], alone[t], atol=1e-5)
  # Padding changes nothing: other values in the masked steps give the same logits on real steps.
  noisy = images.copy()
  noisy[~mask] = 255 - noisy[~mask]
  again = np.asarray(APPLY(params, noisy, sensors * (1 + ~mask[..., None]), prev, mask))
  np.testing.assert_array_equal(again[mask], batch[mask])
  assert np.abs(batch[0, 5] - batch[0, 0]).max() > 1e-3  # the logits move along a flight


def test_a_packed_batch_runs_the_encoder_on_real_steps_only_and_gives_the_same_logits():
  from train_jax import sequences
  params = recurrent.init(jax.random.PRNGKey(0), ARCH)
  lengths = [11, 3, 7]
  images, sensors, prev, mask = _flights(np.random.default_rng(3), lengths)
  flights = [{"images": images[i, :n], "sensors": sensors[i, :n], "prev_commands": prev[i, :n],
              "labels": np.full(n, 2, np.int8), "optimal": np.full(n, 4, np.uint8)} for i, n in enumerate(lengths)]
  batch = sequences.pad(flights, 4)  # one empty row
  assert batch["mask"].shape == (4, 16) and batch["mask"].sum() == 21
  assert len(batch["images"]) == sequences.PACK  # 21 real steps packed, not 4 x 16
  packed = np.asarray(jax.jit(recurrent.apply_packed)(params, batch["images"], batch["sensors"], batch["prev_commands"],
                                             batch["where"], batch["mask"] > 0))
  padded = np.asarray(APPLY(params, images, sensors, prev, mask))
  for i, n in enumerate(lengths):
    np.testing.assert_allclose(packed[i, :n], padded[i, :n], atol=1e-5)


def test_shuffled_epochs_put_flights_of_similar_length_together_and_keep_every_flight():
  from train_jax import sequences
  rng = np.random.default_rng(0)
  lengths = rng.integers(3, 60, 8 * sequences.POOL * 2)
  flights = [{"labels": np.zeros(n, np.int8)} for n in lengths]
  batches = sequences.FlightBatches(flights, 8)
  orders = []
  for e in (0, 0, 1):
    seen = []
    for rows in batches._order(e, seed=0):
      seen += list(rows)
    orders.append(seen)
  assert orders[0] == orders[1] != orders[2]  # one order per epoch, as a resumed run needs
  assert sorted(orders[0]) == list(range(len(lengths)))
  spread = np.mean([np.ptp(lengths[rows]) for rows in batches._order(0, seed=0)])
  assert spread < 0.25 * np.ptp(lengths)  # a batch's flights are of similar length


def test_gradients_through_the_scan_match_finite_differences():
  params = recurrent.init(jax.random.PRNGKey(1), ARCH)
  images, sensors, prev, mask = _flights(np.random.default_rng(3), [5, 2])
  labels = np.random.default_rng(4).integers(0, 5, mask.shape)

  def loss(p):
    logits = recurrent.apply(p, images, sensors, prev, mask)
    nll = -jnp.take_along_axis(jax.nn.log_softmax(logits), labels[..., None], axis=-1)[..., 0]
    return jnp.sum(nll * mask) / mask.sum()

  loss = jax.jit(loss)
  grads = jax.jit(jax.grad(loss))(params)
  p64 = jax.tree_util.tree_map(lambda v: np.asarray(v, np.float64), params)
  for name in ("U_z", "U_n", "W_r"):  # recurrent kernels reach back through the steps
    analytic = np.asarray(grads["gru"][name])
    for index in [(0, 0), (3, 7), (15, 2)]:
      eps = 1e-3
      plus = jax.tree_util.tree_map(lambda v: v.copy(), p64)
      minus = jax.tree_util.tree_map(lambda v: v.copy(), p64)
      plus["gru"][name][index] += eps
      minus["gru"][name][index] -= eps
      to32 = lambda p: jax.tree_util.tree_map(lambda v: jnp.asarray(v, jnp.float32), p)  # noqa: E731
      numeric = (float(loss(to32(plus))) - float(loss(to32(minus)))) / (2 * eps)
      assert analytic[index] == pytest.approx(numeric, rel=0.05, abs=2e-4), (name, index)
  assert np.abs(np.asarray(grads["gru"]["U_z"])).max() > 1e-4


def test_parameter_count_of_the_default_architecture():
  params = recurrent.init(jax.random.PRNGKey(0))
  conv = 8 * 9 + 8 + 16 * 72 + 16 + 8 * 16 * 25 + 8 + 32 * 8 * 49 + 32  # the thesis encoder
  gru = 3 * (493 * 64 + 64 * 64 + 64)  # 480 image features + 3 sensors + 10 one-hot
  assert recurrent.count_params(params) == conv + gru + 64 * 5 + 5


def test_the_shipped_default_is_this_pilot_and_the_thesis_network_ships_beside_it():
  import json

  from tello_mj.models import SHIPPED_MODEL, THESIS_MODEL
  from train_jax.policy import ModelPolicy
  shipped, thesis = (json.loads((m / "model.json").read_text()) for m in (SHIPPED_MODEL, THESIS_MODEL))
  assert (shipped["kind"], shipped["parameters"]) == ("recurrent", recurrent.count_params(
      recurrent.init(jax.random.PRNGKey(0))))
  assert thesis.get("kind", "thesis") == "thesis" and thesis["parameters"] == 34_061
  policy = ModelPolicy(SHIPPED_MODEL)
  assert policy.camera.preset == "fisheye" and policy.model.recurrent


def _memory_flights(path, n_flights=20, n=6, seed=0):
  """Flights that need memory: the first image shows the flight's label as a bright square's
  position, the later ones are blank, and every step's label is the first one's."""
  from tello_mj.pipeline import dataset
  rng = np.random.default_rng(seed)
  with dataset.DatasetWriter(path, {"fake": True, "camera": {"preset": "fisheye"}}, (120, 160)) as w:
    for i in range(n_flights):
      label = int(rng.integers(0, 5))
      images = np.zeros((n, 120, 160), np.uint8)
      images[0, 20:50, 10 + 28 * label:38 + 28 * label] = 255
      w.append_flight({"index": i, "bfs_length": n}, images, np.zeros((n, 3), np.float32),
                      np.full((n, 2), -1, np.int8), np.full(n, label, np.int8))
  return path


def test_twenty_flights_that_need_memory_are_learned(tmp_path):
  from tello_mj.pipeline import dataset
  from train_jax import adam, sequences
  with dataset.Dataset(_memory_flights(tmp_path / "m.h5")) as data:
    flights = sequences.FlightBatches([f for split in ("train", "val", "test")
                                       for f in sequences.FlightBatches.read(data, split, 16).flights], 16)
  arch = recurrent.RecurrentArchitecture(hidden=16)
  state = adam.init(recurrent.init(jax.random.PRNGKey(0), arch))
  weights = jnp.ones(5)
  for epoch in range(60):
    for batch in flights.epoch(epoch):
      state, _ = sequences.train_step(state, batch, weights, 0.0, 3e-3, "set")
    if epoch % 5 == 4 and sequences.evaluate(state.params, flights)["set_accuracy"] > 0.95:
      break
  # Five of every six steps see a blank image and no previous command: only memory gets them right.
  assert sequences.evaluate(state.params, flights)["set_accuracy"] > 0.95


def test_recurrent_training_resumes_to_the_uninterrupted_weights(tmp_path):
  from train_jax import checkpoint, train
  data = _memory_flights(tmp_path / "m.h5", n_flights=12)
  two = train.TrainConfig(epochs=2, patience=5, arch="recurrent", hidden=8, batch=4)
  train.fit(two, data, tmp_path / "straight")
  train.fit(train.TrainConfig(epochs=1, patience=5, arch="recurrent", hidden=8, batch=4), data, tmp_path / "resumed")
  train.fit(two, data, tmp_path / "resumed", resume=True)
  s, card = checkpoint.load_model(tmp_path / "straight")
  r, _ = checkpoint.load_model(tmp_path / "resumed")
  assert card["kind"] == "recurrent" and card["architecture"]["hidden"] == 8 and card["epochs"] == 2
  for x, y in zip(jax.tree_util.tree_leaves(s), jax.tree_util.tree_leaves(r)):
    np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_a_recurrent_policy_carries_its_state_in_a_flight_and_resets_between_flights(tmp_path):
  from tello_mj.pipeline import evaluate, flight
  from tello_mj.sim.rig import Rig
  from train_jax import checkpoint
  from train_jax.policy import ModelPolicy
  arch = recurrent.RecurrentArchitecture(hidden=8)
  params = recurrent.init(jax.random.PRNGKey(5), arch)
  (tmp_path / "m").mkdir()
  checkpoint.save_model(tmp_path / "m", params, {"architecture": arch.to_dict(), "camera": {"preset": "fisheye"}})
  policy = ModelPolicy(tmp_path / "m", "fisheye")

  class Watch(flight.Policy):  # records the model's state after each of its steps
    def __init__(self):
      self.states = []

    def reset(self):
      policy.reset()

    def __call__(self, obs):
      action = policy(obs)
      self.states.append(np.asarray(policy.model.state).copy())
      return action

  watch = Watch()
  with Rig(evaluate.RoomConfig(), evaluate.DroneConfig(), evaluate.CameraConfig()) as rig:
    params_room, _, _ = flight.solvable_scene(flight.evaluation_rng(0, 3), rig, "test flight 3")
    logs = []
    for _ in range(2):
      rig.load(params_room)
      logs.append(flight.fly(rig, params_room, watch, 12))
  first, second = watch.states[:len(logs[0])], watch.states[len(logs[0]):]
  assert logs[0].actions.tolist() == logs[1].actions.tolist()  # reset: the same flight twice
  np.testing.assert_array_equal(np.array(first), np.array(second))
  assert len(first) >= 2 and np.abs(first[-1] - first[0]).max() > 1e-3  # the state moves within one


def test_a_recurrent_network_without_previous_commands_ignores_them_and_flies_as_a_policy(tmp_path):
  from train_jax import checkpoint
  from train_jax.policy import Policy
  arch = recurrent.RecurrentArchitecture(height=48, width=64, filters=(4, 4, 4, 4), kernels=(3, 3, 3, 3),
                                         hidden=16, n_prev=0)
  params = recurrent.init(jax.random.PRNGKey(0), arch)
  assert params["gru"]["W_z"].shape[0] == ARCH.n_inputs() - 10 == arch.n_inputs()
  images, sensors, prev, mask = _flights(np.random.default_rng(4), [5, 3])
  a = np.asarray(APPLY(params, images, sensors, prev, mask))
  b = np.asarray(APPLY(params, images, sensors, (prev + 3) % 5, mask))
  np.testing.assert_array_equal(a, b)  # the previous commands do not enter
  full = recurrent.RecurrentArchitecture(hidden=8, n_prev=0)  # the input size a policy flies
  params = recurrent.init(jax.random.PRNGKey(1), full)
  (tmp_path / "m").mkdir()
  checkpoint.save_model(tmp_path / "m", params, {"architecture": full.to_dict(), "camera": {"preset": "fisheye"}})
  policy = Policy(tmp_path / "m", "fisheye")
  images, sensors, prev, mask = _flights(np.random.default_rng(5), [1], full)
  got = policy.logits(images[:, 0], sensors[:, 0], prev[:, 0])
  np.testing.assert_allclose(got, np.asarray(APPLY(params, images, sensors, prev, mask))[:, 0], atol=1e-5)
  with pytest.raises(ValueError):
    recurrent.RecurrentArchitecture(n_prev=1)
