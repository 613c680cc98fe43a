"""Starting a wider encoder from a trained narrower one (checkpoint.widen, dagger --init with more
--filters): the same commands at first, new channels that learn, and a clear refusal otherwise."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from tello_mj.cli import dagger as dagger_cli
from tello_mj.cli.common import CliError
from tello_mj.pipeline import dagger
from train_jax import checkpoint, model, recurrent

SMALL = dict(height=32, width=32, kernels=(3, 3, 3, 1))  # (32x32 -> 1x1 features: quick to compile)
APPLY = jax.jit(recurrent.apply)


def _params(seed: int, arch, init=recurrent.init) -> dict:
  """Random parameters of `init`'s shapes for `arch` (numpy-drawn: JAX's initialisers compile for
  every new shape, seconds each here), biases included."""
  rng = np.random.default_rng(seed)
  shapes = jax.eval_shape(lambda key: init(key, arch), jax.random.PRNGKey(0))
  return jax.tree_util.tree_map(lambda s: jnp.asarray(rng.normal(0, 0.3, s.shape), jnp.float32), shapes)
NARROW = recurrent.RecurrentArchitecture(filters=(2, 4, 2, 4), hidden=8, **SMALL)
WIDE = recurrent.RecurrentArchitecture(filters=(4, 8, 6, 8), hidden=8, **SMALL)  # the last one wider too


def _inputs(rng, b, t, arch):
  images = rng.integers(0, 256, (b, t, arch.height, arch.width), dtype=np.uint8)
  sensors = rng.normal(0, 1, (b, t, 3)).astype(np.float32)
  prev = rng.integers(-1, 5, (b, t, 2))
  return images, sensors, prev, np.ones((b, t), bool)


def test_a_widened_recurrent_pilot_gives_the_narrow_ones_logits():
  narrow = _params(0, NARROW)
  fresh = _params(1, WIDE)
  wide = checkpoint.widen(narrow, fresh)
  assert recurrent.count_params(wide) == recurrent.count_params(fresh) > recurrent.count_params(narrow)
  args = _inputs(np.random.default_rng(2), 3, 6, NARROW)
  want = np.asarray(APPLY(narrow, *args))
  np.testing.assert_allclose(np.asarray(APPLY(wide, *args)), want, rtol=1e-5, atol=1e-5)
  assert np.abs(want).max() > 0.05
  # The new filters are fresh ones; the weights from them into old channels are zero.
  (w0, _), (w1, _) = wide["conv"][:2]
  np.testing.assert_array_equal(w0[..., 2:], fresh["conv"][0][0][..., 2:])
  np.testing.assert_array_equal(w1[:, :, 2:, :4], 0.0)
  np.testing.assert_array_equal(w1[:, :, :2, :4], narrow["conv"][1][0])
  # The GRU's input rows: the narrow model's for old channels, zero for new ones, sensors as they were.
  cells = np.prod(NARROW.encoder().feature_shape()[:2])
  rows = np.asarray(wide["gru"]["W_z"])[:cells * 8].reshape(cells, 8, -1)
  np.testing.assert_array_equal(rows[:, :4], np.asarray(narrow["gru"]["W_z"])[:cells * 4].reshape(cells, 4, -1))
  np.testing.assert_array_equal(rows[:, 4:], 0.0)
  np.testing.assert_array_equal(wide["gru"]["W_z"][cells * 8:], narrow["gru"]["W_z"][cells * 4:])


def test_the_new_channels_learn():
  """The zero weights out of the new channels get gradients (the channels carry signal), so the
  widened network does not stay the narrow one."""
  wide = checkpoint.widen(recurrent.init(jax.random.PRNGKey(0), NARROW),  # training's initialisation
                          recurrent.init(jax.random.PRNGKey(1), WIDE))
  images, sensors, prev, mask = _inputs(np.random.default_rng(3), 2, 4, NARROW)
  labels = jnp.asarray(np.random.default_rng(4).integers(0, 5, (2, 4)))

  def loss(params):
    logp = jax.nn.log_softmax(APPLY(params, images, sensors, prev, mask))
    return -jnp.mean(jnp.take_along_axis(logp, labels[..., None], -1))

  grads = jax.jit(jax.grad(loss))(wide)
  assert float(jnp.abs(grads["conv"][1][0][:, :, 2:, :4]).max()) > 1e-6  # into old channels, from new
  cells = np.prod(NARROW.encoder().feature_shape()[:2])
  assert float(jnp.abs(grads["gru"]["W_z"][:cells * 8].reshape(cells, 8, -1)[:, 4:]).max()) > 1e-6


def test_a_widened_thesis_network_gives_the_narrow_ones_logits():
  narrow_arch = model.Architecture(filters=(2, 4, 2, 4), **SMALL)
  narrow = _params(0, narrow_arch, model.init)
  wide = checkpoint.widen(narrow, _params(1, model.Architecture(filters=(3, 4, 5, 6), **SMALL), model.init))
  rng = np.random.default_rng(5)
  images = rng.integers(0, 256, (4, 32, 32), dtype=np.uint8)
  sensors, prev = rng.normal(0, 1, (4, 3)).astype(np.float32), rng.integers(-1, 5, (4, 2))
  apply = jax.jit(model.apply)
  np.testing.assert_allclose(np.asarray(apply(wide, images, sensors, prev)),
                             np.asarray(apply(narrow, images, sensors, prev)), rtol=1e-5, atol=1e-5)


def test_another_network_is_refused_by_name():
  narrow = _params(0, NARROW)
  same = checkpoint.starting_point(narrow, _params(1, NARROW))
  assert all(np.array_equal(a, b) for a, b in zip(jax.tree_util.tree_leaves(same), jax.tree_util.tree_leaves(narrow)))
  others = {"fewer filters": recurrent.RecurrentArchitecture(filters=(2, 2, 2, 4), hidden=8, **SMALL),
            "another hidden size": recurrent.RecurrentArchitecture(filters=(4, 8, 6, 8), hidden=16, **SMALL),
            "other kernels": recurrent.RecurrentArchitecture(filters=(4, 8, 6, 8), hidden=8, height=32, width=32,
                                                             kernels=(1, 3, 3, 1))}
  for why, arch in others.items():
    fresh = _params(1, arch)
    assert checkpoint.widen(narrow, fresh) is None, why
    with pytest.raises(ValueError, match="the model to start from is another network"):
      checkpoint.starting_point(narrow, fresh)


def test_dagger_init_takes_a_narrower_model_with_more_filters(tmp_path):
  checkpoint.save_model(tmp_path, _params(0, NARROW),
                        {"architecture": NARROW.to_dict(), "kind": "recurrent"})
  wider = dagger.training(arch="recurrent", hidden=8, filters=(4, 8, 6, 8))
  dagger_cli._check_init(dagger.DaggerConfig(rounds=1, samples_per_round=9, init=str(tmp_path), train=wider))
  for filters in ((2, 4, 2, 2), (4, 8, 1, 8)):
    with pytest.raises(CliError, match=r"filters 2,4,2,4; give the same filters \(or, each, more"):
      dagger_cli._check_init(dagger.DaggerConfig(rounds=1, samples_per_round=9, init=str(tmp_path),
                                                 train=dataclasses.replace(wider, filters=filters)))


def test_training_from_a_narrower_model_starts_from_its_commands(tmp_path):
  """train.fit given a narrower model's weights trains the wider network from them: with a step
  size too small to move them, the trained model's logits are the narrow model's (another network
  is refused as `starting_point` is, above)."""
  from test_recurrent import _memory_flights

  from train_jax import train
  data = _memory_flights(tmp_path / "m.h5", n_flights=8)
  narrow = _params(0, recurrent.RecurrentArchitecture(hidden=8))
  config = train.TrainConfig(epochs=1, patience=1, arch="recurrent", hidden=8, batch=4, filters=(8, 16, 16, 32),
                             lr=1e-12)
  train.fit(config, data, tmp_path / "wide", init=narrow)
  wide, card = checkpoint.load_model(tmp_path / "wide")
  assert tuple(card["architecture"]["filters"]) == (8, 16, 16, 32)
  args = _inputs(np.random.default_rng(6), 2, 5, recurrent.RecurrentArchitecture())
  np.testing.assert_allclose(np.asarray(APPLY(wide, *args)), np.asarray(APPLY(narrow, *args)),
                             rtol=1e-4, atol=1e-4)
