"""The history baseline (`--arch history`): each sample's context from its own flight, the same
context while flying, the thesis network left as it was, and a flight only a longer command
history can learn."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from train_jax import history, model


def test_context_takes_commands_and_frames_from_the_samples_own_flight():
  # Two flights of 4 and 3 samples; the stored prev commands are (1 back, 2 back).
  prev = np.array([[-1, -1], [3, -1], [2, 3], [4, 2],  # flight 0 sent 3, 2, 4, (then 0)
                   [0, -1], [2, 0], [2, 2]])           # flight 1 was placed flying (takeoff), sent 2, 2
  frame_rows, commands = history.context(np.array([4, 3]), prev, n_prev=4, frames=3)
  assert commands.tolist() == [[-1, -1, -1, -1], [3, -1, -1, -1], [2, 3, -1, -1], [4, 2, 3, -1],
                               [0, -1, -1, -1], [2, 0, -1, -1], [2, 2, 0, -1]]
  assert frame_rows.tolist() == [[0, 0, 0], [1, 0, 0], [2, 1, 0], [3, 2, 1],
                                 [4, 4, 4], [5, 4, 4], [6, 5, 4]]  # clamped at each flight's start


def test_the_flying_state_builds_the_same_context_as_the_file():
  rng = np.random.default_rng(0)
  lengths = np.array([7, 5])
  sent = [rng.integers(0, 5, n) for n in lengths]
  prev = np.concatenate([[(-1 if t < 1 else s[t - 1], -1 if t < 2 else s[t - 2]) for t in range(len(s))]
                         for s in sent])
  images = rng.integers(0, 256, (lengths.sum(), 6, 8), dtype=np.uint8)
  frame_rows, commands = history.context(lengths, prev, n_prev=6, frames=3)
  start = 0
  for n in lengths:  # one flight at a time, as a policy sees it
    state = history.HistoryState(6, 3)
    for t in range(start, start + n):
      got_images, got_commands = state.step(images[t:t + 1], prev[t:t + 1])
      np.testing.assert_array_equal(got_commands[0], commands[t])
      np.testing.assert_array_equal(got_images[0], images[frame_rows[t]])
    start += n


def test_the_thesis_network_is_unchanged_and_the_history_adds_its_inputs():
  thesis = model.Architecture()
  assert model.count_params(model.init(jax.random.PRNGKey(0), thesis)) == 34_061
  assert "frames" not in thesis.to_dict()  # model.json of the thesis network as before
  longer = model.Architecture(n_prev=8, frames=3)
  # 6 more one-hot commands into the first dense layer (32 units); 2 more channels into the first conv (8).
  assert model.count_params(model.init(jax.random.PRNGKey(0), longer)) == 34_061 + 6 * 5 * 32 + 2 * 9 * 8
  assert model.Architecture.from_dict(longer.to_dict()) == longer
  with pytest.raises(ValueError):
    model.Architecture(n_prev=1)


SMALL = dict(height=48, width=64, filters=(4, 4, 4, 4), kernels=(3, 3, 3, 3))  # quick to train


def _counting_flights(path, n_flights=24, n=8, shape=(120, 160)):
  """Flights whose label at step t is 2 (forward) for 5 steps, then 3 (turn) for ever: a blank
  image and a constant sensor, so only the number of forwards already sent tells them apart; the
  last 2 commands cannot (forward, forward is seen at steps 2-5), the last 6 can."""
  from tello_mj.pipeline import dataset
  labels = np.array([2, 2, 2, 2, 2, 3, 3, 3][:n], np.int8)
  prev = np.array([(-1 if t < 1 else labels[t - 1], -1 if t < 2 else labels[t - 2]) for t in range(n)], np.int8)
  with dataset.DatasetWriter(path, {"fake": True, "camera": {"preset": "fisheye"}}, shape) as w:
    for i in range(n_flights):
      w.append_flight({"index": i, "bfs_length": n}, np.zeros((n, *shape), np.uint8),
                      np.zeros((n, 3), np.float32), prev, labels)
  return path


@pytest.mark.parametrize("n_prev, learnable", [(2, False), (6, True)])
def test_only_a_long_enough_history_learns_to_count(tmp_path, n_prev, learnable):
  from tello_mj.pipeline import dataset
  from train_jax import adam, train
  arch = model.Architecture(n_prev=n_prev, **SMALL)
  with dataset.Dataset(_counting_flights(tmp_path / "c.h5", shape=(48, 64))) as data:
    batches = history.HistoryBatches(data, "train", 16, arch)
  state = adam.init(model.init(jax.random.PRNGKey(0), arch))
  config = train.TrainConfig(batch=16, l2=0.0, lr=1e-2)
  for epoch in range(100 if learnable else 30):  # (the short history's bound holds however long it trains)
    state, _ = train.run_epoch(state, batches.epoch(epoch), jnp.ones(5), config)
    if epoch % 10 == 9 and history.evaluate(state.params, batches)["accuracy"] == 1.0:
      break
  accuracy = history.evaluate(state.params, batches)["accuracy"]
  # With 2 commands, (forward, forward) at steps 2-5 hides whether step 5 turns: at best 7 of 8.
  assert accuracy == 1.0 if learnable else accuracy <= 7 / 8 + 1e-9


def test_a_trained_history_model_flies_with_the_context_it_was_trained_on(tmp_path):
  from tello_mj.pipeline import dataset
  from train_jax import checkpoint, train
  from train_jax.policy import Policy
  data = _counting_flights(tmp_path / "c.h5", n_flights=12)
  out = train.fit(train.TrainConfig(epochs=1, batch=8, arch="history", history=6, frames=2), data, tmp_path / "h")
  _, card = checkpoint.load_model(tmp_path / "h")
  assert card["kind"] == "history" and card["architecture"]["n_prev"] == 6 and card["architecture"]["frames"] == 2
  assert card["parameters"] == 34_061 + 4 * 5 * 32 + 9 * 8 and out["epochs"] == 1
  policy = Policy(tmp_path / "h", "fisheye")
  arch = model.Architecture(n_prev=6, frames=2)
  with dataset.Dataset(data) as d:
    split = history.HistoryBatches(d, "test", 1, arch)
    flight = split.take(np.arange(8))  # the split's first flight, with its file-built context
    raw = d.read(d.split_indices("test")[:8])
  for rep in range(2):  # a second flight after reset() sees the same context again
    policy.reset()
    for t in range(8):
      got = policy.logits(raw["images"][t:t + 1], raw["sensors"][t:t + 1], raw["prev_commands"][t:t + 1])
      want = model.apply(policy.params, flight["images"][t:t + 1], flight["sensors"][t:t + 1],
                         flight["prev_commands"][t:t + 1].astype(np.int32))
      np.testing.assert_allclose(got, np.asarray(want), rtol=1e-5, atol=1e-6)


def test_a_dagger_round_trains_the_history_network_it_is_given(tmp_path):  # (warm starts: test_dagger.py)
  from tello_mj.pipeline.dagger import DaggerConfig, training
  from train_jax import checkpoint, train
  data = _counting_flights(tmp_path / "c.h5", n_flights=12)
  config = DaggerConfig(rounds=2, samples_per_round=10, train=training(epochs=1, arch="history", history=4, frames=2))
  assert config.identity()["train"]["history"] == 4
  train.fit_dagger_round(data, tmp_path / "r0", None, config)
  _, card = checkpoint.load_model(tmp_path / "r0")
  assert card["kind"] == "history" and card["architecture"]["n_prev"] == 4 and card["architecture"]["frames"] == 2
