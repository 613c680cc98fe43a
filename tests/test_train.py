"""train_jax: the thesis CNN, Adam, the weighted loss, metrics, training runs and the policy."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import config_file

from tello_mj import cli
from tello_mj.pipeline import dataset
from train_jax import adam, checkpoint, metrics, model, train
from train_jax.policy import Policy


def test_parameter_count_and_output_shape():
  params = model.init(jax.random.PRNGKey(0))
  assert model.count_params(params) == 34_061
  logits = jax.jit(model.apply)(params, jnp.zeros((4, 120, 160)), jnp.zeros((4, 3)), -jnp.ones((4, 2), jnp.int32))
  assert logits.shape == (4, 5)
  probs = jax.nn.softmax(logits)
  np.testing.assert_allclose(probs.sum(axis=1), 1.0, rtol=1e-6)
  assert all(float(jnp.abs(b).max()) == 0 for _, b in params["conv"] + params["dense"])


def test_other_image_sizes_change_the_count():
  arch = model.Architecture(height=210, width=280)
  h, w, c = arch.feature_shape()
  params = model.init(jax.random.PRNGKey(0), arch)
  dense_in = h * w * c + 3 + 10
  assert model.count_params(params) == 17_032 + dense_in * 32 + 32 + 1_056 + 165
  assert model.apply(params, jnp.zeros((2, 210, 280)), jnp.zeros((2, 3)), jnp.zeros((2, 2), jnp.int32)).shape == (2, 5)
  with pytest.raises(ValueError, match="too small"):
    model.Architecture(height=30, width=40).feature_shape()


@pytest.mark.parametrize("batch, levels", [(32, None), (5, None), (8, 3)])
def test_fast_convolution_and_pooling_match_automatic_differentiation(batch, levels):
  """levels None: continuous images (no ties); 3: uint8 images of 3 grey levels, where most pooling
  windows of the first layer hold equal maxima."""
  key = jax.random.PRNGKey(3)
  params = model.init(key)
  params["conv"] = [(w, jax.random.normal(jax.random.fold_in(key, i), b.shape) * 0.1)
                    for i, (w, b) in enumerate(params["conv"])]
  rng = np.random.default_rng(0)
  if levels is None:
    images = jnp.asarray(rng.random((batch, 120, 160), dtype=np.float32))
  else:
    images = jnp.asarray(rng.integers(0, levels, (batch, 120, 160), dtype=np.uint8) * 100)
  sensors = jnp.asarray(rng.random((batch, 3), dtype=np.float32))
  prev = jnp.asarray(rng.integers(-1, 5, (batch, 2)))
  args = (images, sensors, prev)  # (each side compiled as one program, as training compiles it)
  np.testing.assert_allclose(jax.jit(model.apply)(params, *args), jax.jit(model.apply_reference)(params, *args),
                             rtol=1e-4, atol=1e-5)
  grad = lambda f: jax.jit(jax.grad(lambda p, *a: jnp.sum(jnp.sin(f(p, *a)))))  # noqa: E731
  fast, ref = grad(model.apply)(params, *args), grad(model.apply_reference)(params, *args)
  for a, b in zip(jax.tree_util.tree_leaves(fast), jax.tree_util.tree_leaves(ref)):
    np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-5 * float(jnp.abs(b).max()))


@pytest.mark.parametrize("shape, k", [((3, 120, 160), 3), ((2, 25, 19), 5)])
def test_the_image_block_gives_the_plain_blocks_values_bit_for_bit_and_its_gradients(shape, k):
  """The first block (one input channel) at the pooling corners only: the same floats as pooling
  the full-resolution activation (a shipped model flies as before), odd sizes included, and the
  gradients of the plain formulation to float rounding, the image's too."""
  rng = np.random.default_rng(k)
  x = jnp.asarray(rng.random((*shape, 1), dtype=np.float32))
  w = jnp.asarray(rng.normal(0, 0.5, (k, k, 1, 8)), jnp.float32)
  b = jnp.asarray(rng.normal(0, 0.1, 8), jnp.float32)
  plain = lambda x, w, b: model.max_pool(jax.nn.relu(model.conv(x, w) + b))  # noqa: E731
  np.testing.assert_array_equal(jax.jit(model.block)(x, w, b), jax.jit(plain)(x, w, b))
  loss = lambda f: jax.jit(jax.grad(lambda *a: jnp.sum(jnp.sin(3 * f(*a))), argnums=(0, 1, 2)))  # noqa: E731
  for got, want in zip(loss(model.block)(x, w, b), loss(plain)(x, w, b)):
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-5 * float(jnp.abs(want).max()))


def test_max_pool_gradient_goes_to_the_first_maximum():
  x = jnp.array([[1.0, 3.0, 3.0, 0.0, 9.0],
                 [3.0, 2.0, 1.0, 1.0, 9.0],
                 [5.0, 5.0, 0.0, 0.0, 9.0]]).reshape(1, 3, 5, 1)
  y, pullback = jax.vjp(model.max_pool, x)
  np.testing.assert_array_equal(y[0, :, :, 0], [[3.0, 3.0]])
  (dx,) = pullback(jnp.array([[2.0, 7.0]]).reshape(1, 1, 2, 1))
  np.testing.assert_array_equal(dx[0, :, :, 0], [[0, 2, 7, 0, 0],
                                                 [0, 0, 0, 0, 0],
                                                 [0, 0, 0, 0, 0]])
  # four equal values: one of them takes the whole gradient
  (dx,) = jax.vjp(model.max_pool, jnp.zeros((1, 2, 2, 1)))[1](jnp.ones((1, 1, 1, 1)))
  np.testing.assert_array_equal(dx[0, :, :, 0], [[1, 0], [0, 0]])


def test_glorot_limits():
  params = model.init(jax.random.PRNGKey(1))
  w = params["conv"][3][0]  # 7x7x8x32
  limit = np.sqrt(6 / (49 * 8 + 49 * 32))
  assert float(jnp.abs(w).max()) <= limit and float(jnp.abs(w).max()) > 0.95 * limit


def _numpy_adam(params, grads_seq, lr=1e-3, b1=0.9, b2=0.999, eps=1e-7):
  m = {k: np.zeros_like(v) for k, v in params.items()}
  v = {k: np.zeros_like(x) for k, x in params.items()}
  p = {k: x.copy() for k, x in params.items()}
  for t, g in enumerate(grads_seq, start=1):
    for k in p:
      m[k] = b1 * m[k] + (1 - b1) * g[k]
      v[k] = b2 * v[k] + (1 - b2) * g[k] ** 2
      p[k] = p[k] - lr * (m[k] / (1 - b1**t)) / (np.sqrt(v[k] / (1 - b2**t)) + eps)
  return p


def test_adam_matches_numpy_over_20_steps():
  rng = np.random.default_rng(0)
  params = {"a": rng.normal(size=(3, 4)).astype(np.float32), "b": rng.normal(size=5).astype(np.float32)}
  grads = [{k: rng.normal(size=v.shape).astype(np.float32) for k, v in params.items()} for _ in range(20)]
  state = adam.init(jax.tree_util.tree_map(jnp.asarray, params))
  for g in grads:
    state = adam.update(jax.tree_util.tree_map(jnp.asarray, g), state)
  want = _numpy_adam({k: v.astype(np.float64) for k, v in params.items()},
                     [{k: v.astype(np.float64) for k, v in g.items()} for g in grads])
  for k in params:
    np.testing.assert_allclose(np.asarray(state.params[k]), want[k], atol=1e-6)


@pytest.mark.parametrize("jit", [False, True])
def test_adam_minimises_a_quadratic(jit):
  target = {"x": jnp.array([1.0, -2.0]), "nested": {"y": jnp.array(3.0)}}
  loss = lambda p: jnp.sum((p["x"] - target["x"]) ** 2) + (p["nested"]["y"] - target["nested"]["y"]) ** 2  # noqa: E731
  step = lambda s: adam.update(jax.grad(loss)(s.params), s, lr=0.05)  # noqa: E731
  step = jax.jit(step) if jit else step
  state = adam.init({"x": jnp.zeros(2), "nested": {"y": jnp.array(0.0)}})
  for _ in range(600):
    state = step(state)
  assert float(loss(state.params)) < 1e-4


def test_adam_refuses_a_mismatched_gradient_tree():
  state = adam.init({"a": jnp.zeros(2)})
  with pytest.raises(TypeError, match="tree"):
    adam.update({"b": jnp.zeros(2)}, state)


def _batch(labels):
  n = len(labels)
  return {"images": jnp.zeros((n, 120, 160)), "sensors": jnp.zeros((n, 3)),
          "prev_commands": -jnp.ones((n, 2), jnp.int32), "labels": jnp.asarray(labels, jnp.int32),
          "mask": jnp.ones(n)}


def test_class_weights_and_l2():
  params = model.init(jax.random.PRNGKey(0))
  weights = jnp.asarray(train.TrainConfig().class_weights)
  # Zero logits: every sample has the same cross-entropy, log(5); only the weight differs.
  zero = jax.tree_util.tree_map(jnp.zeros_like, params)
  takeoff = train.loss_fn(zero, _batch([0]), weights, 0.0)
  forward = train.loss_fn(zero, _batch([2]), weights, 0.0)
  assert float(forward) == pytest.approx(np.log(5), rel=1e-6)
  assert float(takeoff) == pytest.approx(8 * float(forward), rel=1e-6)
  with_l2 = train.loss_fn(params, _batch([2]), weights, 0.005)
  without = train.loss_fn(params, _batch([2]), weights, 0.0)
  kernels = sum(float(jnp.sum(w * w)) for w, _ in params["conv"] + params["dense"])
  assert float(with_l2 - without) == pytest.approx(0.005 * kernels, rel=1e-5)


def test_set_loss_equals_the_label_loss_for_one_element_sets_and_weighs_the_whole_set():
  params = model.init(jax.random.PRNGKey(1))
  weights = jnp.asarray(train.TrainConfig().class_weights)
  batch = _batch([0, 2, 3, 4, 1])
  batch["optimal"] = 1 << batch["labels"]
  single = train.loss_fn(params, batch, weights, 0.005)
  as_set = train.loss_fn(params, batch, weights, 0.005, target="set")
  assert float(as_set) == pytest.approx(float(single), rel=1e-6)
  # A turn whose set is {cw, ccw}: -log(p_cw + p_ccw), weighted as the cw label.
  zero = jax.tree_util.tree_map(jnp.zeros_like, params)
  tie = {**_batch([3]), "optimal": jnp.asarray([(1 << 3) | (1 << 4)], jnp.int32)}
  assert float(train.loss_fn(zero, tie, weights, 0.0, target="set")) == pytest.approx(
      1.6 * -np.log(2 / 5), rel=1e-6)
  assert metrics.set_accuracy(np.array([0b11000, 0b00100, 0b00001]), np.array([4, 3, 0])) == pytest.approx(2 / 3)


def test_metrics_on_a_hand_computed_example():
  labels = np.array([0, 0, 1, 2, 2, 2, 3, 4])
  preds = np.array([0, 1, 1, 2, 2, 3, 3, 3])
  matrix = metrics.confusion(labels, preds)
  assert matrix.tolist() == [[1, 1, 0, 0, 0], [0, 1, 0, 0, 0], [0, 0, 2, 1, 0], [0, 0, 0, 1, 0],
                             [0, 0, 0, 1, 0]]
  s = metrics.summary(matrix)
  assert s["accuracy"] == pytest.approx(5 / 8)
  # per class F1: takeoff 2/3 (p 1, r 1/2), land 2/3 (p 1/2, r 1), forward 4/5, cw 2/5 (p 1/3, r 1), ccw 0
  assert s["per_class"]["cw"]["precision"] == pytest.approx(1 / 3)
  assert s["macro_f1"] == pytest.approx((2 / 3 + 2 / 3 + 4 / 5 + 2 / 4 + 0) / 5)
  image = metrics.confusion_image(matrix)
  assert image.ndim == 3 and image.std() > 10


def _fake_data(path, n_flights=30, size=(120, 160), seed=0):
  """A learnable dataset: the label is written into the image as a bright square's position."""
  rng = np.random.default_rng(seed)
  with dataset.DatasetWriter(path, {"fake": True, "camera": {"preset": "fisheye"}}, size) as w:
    for i in range(n_flights):
      n = 12
      labels = rng.integers(0, 5, n).astype(np.int8)
      images = np.zeros((n, *size), np.uint8)
      for j, label in enumerate(labels):
        images[j, 20:50, 10 + 28 * int(label):38 + 28 * int(label)] = 255
      w.append_flight({"index": i, "bfs_length": n}, images, rng.random((n, 3)).astype(np.float32),
                      np.full((n, 2), -1, np.int8), labels)
  return path


def test_overfits_256_fixed_samples():
  rng = np.random.default_rng(0)
  labels = rng.integers(0, 5, 256)
  images = np.zeros((256, 120, 160), np.uint8)
  for j, label in enumerate(labels):
    images[j, 20:50, 10 + 28 * int(label):38 + 28 * int(label)] = 255
  rows = {"images": images, "sensors": np.zeros((256, 3), np.float32),
          "prev_commands": np.full((256, 2), -1), "labels": labels}
  state = adam.init(model.init(jax.random.PRNGKey(0)))
  weights = jnp.asarray(train.TrainConfig().class_weights)
  everything = train.pad_batch(rows, 256)
  first = float(train.loss_fn(state.params, everything, weights, 0.0))
  batches = [train.pad_batch({k: v[i:i + 32] for k, v in rows.items()}, 32) for i in range(0, 256, 32)]
  losses = []
  for epoch in range(40):  # the budget: 320 steps of 32
    for batch in batches:
      state, _ = train.train_step(state, batch, weights, 0.0, 3e-3, False)
    losses.append(float(train.loss_fn(state.params, everything, weights, 0.0)))
    if losses[-1] < 0.1 * first:
      break
  assert losses[-1] < 0.1 * first, (first, losses)


def test_same_seed_same_weights_and_resume_equals_uninterrupted(tmp_path):
  data = _fake_data(tmp_path / "d.h5", n_flights=16)  # (two runs of one seed, one resumed: weight for weight equal)
  two = train.TrainConfig(epochs=2, seed=3, patience=5)
  train.fit(two, data, tmp_path / "straight")
  train.fit(train.TrainConfig(epochs=1, seed=3, patience=5), data, tmp_path / "resumed")
  train.fit(two, data, tmp_path / "resumed", resume=True)
  s, _ = checkpoint.load_model(tmp_path / "straight")
  r, card = checkpoint.load_model(tmp_path / "resumed")
  for x, y in zip(jax.tree_util.tree_leaves(s), jax.tree_util.tree_leaves(r)):
    np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
  history = json.loads((tmp_path / "resumed" / "history.json").read_text())
  assert [h["epoch"] for h in history] == [1, 2] and card["epochs"] == 2
  straight = json.loads((tmp_path / "straight" / "history.json").read_text())
  assert [h["val_macro_f1"] for h in history] == [h["val_macro_f1"] for h in straight]


def test_a_checkpoint_of_another_target_does_not_resume(tmp_path):
  data = _fake_data(tmp_path / "d.h5", n_flights=16)
  with dataset.Dataset(data) as d:
    arch = model.Architecture()
    label = train._run_identity(train.TrainConfig(), d, arch)["settings"]
    as_set = train._run_identity(train.TrainConfig(target="set"), d, arch)["settings"]
  assert label["target"] == "label" and as_set["target"] == "set"
  train.fit(train.TrainConfig(epochs=1, target="set"), data, tmp_path / "s")
  with pytest.raises(checkpoint.CheckpointError, match="other settings"):
    train.fit(train.TrainConfig(epochs=2), data, tmp_path / "s", resume=True)


def test_train_cli_and_policy(tmp_path, capsys):
  data = _fake_data(tmp_path / "d.h5", n_flights=40)
  out = tmp_path / "run"
  assert cli.main(["train", "--data", str(data), "--out", str(out), "--epochs", "3"]) == 0
  printed = capsys.readouterr().out
  assert "test: accuracy" in printed and "macro-F1" in printed
  for name in ("model.npz", "model.json", "metrics.json", "confusion.png", "history.json"):
    assert (out / name).stat().st_size > 0
  with np.load(out / "model.npz") as f:
    assert sum(f[k].size for k in f.files) == 34_061
  card = json.loads((out / "model.json").read_text())
  assert card["camera"]["preset"] == "fisheye" and card["parameters"] == 34_061
  policy = Policy(out, camera="fisheye")
  with dataset.Dataset(data) as d:
    rows = d.read(d.split_indices("test")[:64])
  batch = policy.batch(rows["images"], rows["sensors"], rows["prev_commands"])
  assert batch.shape == (64,) and set(batch.tolist()) <= set(range(5))
  assert policy(rows["images"][0], rows["sensors"][0], rows["prev_commands"][0]) == batch[0]
  assert (batch == rows["labels"]).mean() > 0.5  # it learned the squares
  with pytest.raises(checkpoint.CheckpointError, match="front"):
    Policy(out, camera="front")


def test_wider_encoders_train_and_fly_and_the_thesis_filters_keep_old_identities(tmp_path):
  data = _fake_data(tmp_path / "d.h5", n_flights=20)
  out = tmp_path / "wide"
  wider = config_file(tmp_path / "wide.json", filters=[4, 8, 12, 16])
  assert cli.main(["train", "--data", str(data), "--out", str(out), "--epochs", "1", "--config", wider]) == 0
  card = json.loads((out / "model.json").read_text())
  wide = model.Architecture(filters=(4, 8, 12, 16))
  assert card["architecture"]["filters"] == [4, 8, 12, 16] and card["parameters"] == model.count_params(
      model.init(jax.random.PRNGKey(0), wide)) != 34_061
  with np.load(out / "model.npz") as f:
    assert f["conv2_w"].shape == (5, 5, 8, 12)
  with dataset.Dataset(data) as d:
    rows = d.read(d.split_indices("test")[:4])
    assert Policy(out, camera="fisheye").batch(rows["images"], rows["sensors"], rows["prev_commands"]).shape == (4,)
    for arch in ("thesis", "recurrent"):
      plain = train._run_identity(train.TrainConfig(arch=arch, filters=[8, 16, 8, 32]), d, model.Architecture())
      assert plain["settings"]["filters"] == [8, 16, 8, 32]  # (as the checkpoint stores it)
  # (the recurrent pilot's own filters: test_config.py trains one with 4,4,4,8)
  for bad in ((8, 16, 8), (8, 0, 8, 32)):
    with pytest.raises(ValueError, match="filters must be"):
      train.TrainConfig(filters=bad)


@pytest.mark.parametrize("problem, message", [("missing", "no such file"), ("corrupt", "not an HDF5"),
                                              ("empty_split", "split"), ("batch0", "--batch"),
                                              ("filters", "filters")])
def test_train_errors_are_one_line(tmp_path, capsys, problem, message):
  data = tmp_path / "d.h5"
  args = ["train", "--data", str(data), "--out", str(tmp_path / "run")]
  if problem == "corrupt":
    data.write_bytes(b"not hdf5")
  elif problem == "empty_split":
    _fake_data(data, n_flights=2)
  elif problem == "batch0":
    _fake_data(data)
    args += ["--batch", "0"]
  elif problem == "filters":
    _fake_data(data)
    args += ["--config", config_file(tmp_path / "c.json", filters=[8, 16, "x", 32])]
  assert cli.main(args) == 2
  err = capsys.readouterr().err
  assert err.count("\n") == 1 and "Traceback" not in err and message in err, err


def test_policy_refuses_a_missing_or_foreign_model(tmp_path):
  with pytest.raises(checkpoint.CheckpointError, match="no trained model"):
    Policy(tmp_path)
  params = model.init(jax.random.PRNGKey(0))
  checkpoint.save_model(tmp_path, params, {"architecture": {**model.Architecture().to_dict(),
                                                            "kernels": [3, 3, 3, 3]}})
  with pytest.raises(checkpoint.CheckpointError, match="architecture"):
    Policy(tmp_path)


def test_bf16_compute_stays_close_to_float32():
  params = model.init(jax.random.PRNGKey(2))
  rng = np.random.default_rng(2)
  images = jnp.asarray(rng.integers(0, 256, (4, 120, 160), dtype=np.uint8))
  sensors, prev = jnp.asarray(rng.random((4, 3), dtype=np.float32)), jnp.zeros((4, 2), jnp.int32)
  apply = jax.jit(model.apply, static_argnums=4)
  full = apply(params, images, sensors, prev, jnp.float32)
  half = apply(params, images, sensors, prev, jnp.bfloat16)
  assert half.dtype == jnp.float32
  np.testing.assert_allclose(np.asarray(half), np.asarray(full), atol=0.1 * float(jnp.abs(full).max()) + 1e-3)
  state = adam.init(params)
  rows = {"images": np.asarray(images), "sensors": np.asarray(sensors), "prev_commands": np.zeros((4, 2)),
          "labels": np.array([0, 1, 2, 3])}
  new, loss = train.train_step(state, train.pad_batch(rows, 4), jnp.ones(5), 0.005, 1e-3, True)
  assert np.isfinite(float(loss)) and int(new.step) == 1
  assert new.params["dense"][0][0].dtype == jnp.float32  # parameters stay float32
