"""Training with grey twins (`--consistency`): each flight and its twin in one batch, a KL term that
moves the flight's commands towards its twin's and never the twin's, and the option through
train, dagger and the CLI."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import config_file

from tello_mj import cli
from tello_mj.models import SHIPPED_MODEL
from tello_mj.pipeline import dagger, dataset
from train_jax import checkpoint, sequences, train


def _twins_file(path, n_flights=20, seed=0):
  """`_pairs`'s flights and their twins (as dagger numbers them) at the camera's 160x120, in a file."""
  flights, _ = _pairs(np.random.default_rng(seed), n_flights, 120, 160)
  with dataset.DatasetWriter(path, {"fake": True, "camera": {"preset": "fisheye"}}, (120, 160)) as w:
    for k, f in enumerate(flights):
      twin_of = k - n_flights if k >= n_flights else -1
      index = k if twin_of < 0 else twin_of + dagger.TWIN_OFFSET
      w.append_flight({"index": index, "twin_of": twin_of, "bfs_length": len(f["labels"])}, f["images"],
                      f["sensors"], f["prev_commands"], f["labels"])
  return path


def _without_twins(data, path):
  """`data`'s flights without their grey twins, in a file at `path`."""
  with dataset.Dataset(data) as d, dataset.DatasetWriter(path, d.config, d.image_shape) as w:
    rows = d.read(np.arange(d.n_samples))
    for f in d.flights[d.flights["twin_of"] < 0]:
      part = slice(int(f["first_sample"]), int(f["first_sample"] + f["n_samples"]))
      w.append_flight({"index": int(f["index"]), "bfs_length": 3}, rows["images"][part], rows["sensors"][part],
                      rows["prev_commands"][part], rows["labels"][part])
  return path


def test_twin_rows_pair_each_flight_with_its_grey_twin():
  flights = np.zeros(5, dataset.FLIGHT_DTYPE)
  flights["index"], flights["twin_of"] = [3, 7, 103, 9, 107], [-1, -1, 3, -1, 7]
  assert sequences.twin_rows(flights).tolist() == [2, 4, -1, -1, -1]


def test_an_epoch_with_twins_puts_each_twin_half_a_batch_below_its_flight_and_keeps_every_flight():
  rng = np.random.default_rng(0)
  n = 8 * sequences.POOL
  lengths = rng.integers(3, 60, n)
  flights = [{"labels": np.zeros(k, np.int8), "optimal": np.ones(k, np.uint8), "images": np.zeros((k, 2, 2), np.uint8),
              "sensors": np.zeros((k, 3), np.float32), "prev_commands": np.zeros((k, 2), np.int8)}
             for k in np.concatenate([lengths, lengths, [5, 6, 7]])]
  twins = np.concatenate([np.arange(n, 2 * n), np.full(n + 3, -1)])  # flight i's twin: row n + i; three alone
  twins[:2] = -1  # two flights whose twins are not in the split: their twins come alone
  batches = sequences.FlightBatches(flights, 8, twins)
  orders = [batches._order(e, seed=0) for e in (0, 0, 1)]
  assert [r.tolist() for r in orders[0]] == [r.tolist() for r in orders[1]] != [r.tolist() for r in orders[2]]
  seen = np.concatenate(orders[0])
  assert sorted(seen[seen >= 0].tolist()) == list(range(len(flights)))  # every flight once, no other
  pairs = 0
  for rows in orders[0]:
    assert len(rows) == 8
    for flight, twin in zip(rows[:4], rows[4:]):
      assert twin == (twins[flight] if flight >= 0 else -1)
      pairs += twin >= 0
  assert pairs == n - 2
  rows = next(r for r in orders[0] if (r < 0).any())
  batch = batches._batch(rows)  # an empty row: no steps, mask 0
  assert batch["mask"][rows < 0].sum() == 0 and (batch["mask"][rows >= 0].sum(1) == lengths_of(flights, rows)).all()
  with pytest.raises(ValueError, match="even batch size"):
    sequences.FlightBatches(flights, 7, twins)


def test_the_twin_kl_is_zero_for_equal_policies_and_moves_the_flight_only():
  rng = np.random.default_rng(1)
  logits = jnp.asarray(rng.normal(0, 1, (4, 6, 5)), jnp.float32)
  mask = jnp.ones((4, 6)).at[1, 4:].set(0.0)
  same = jnp.concatenate([logits[:2], logits[:2]])
  assert float(sequences.twin_kl(same, mask)) == pytest.approx(0.0, abs=1e-6)
  p, q = jax.nn.softmax(logits[2:]), jax.nn.softmax(logits[:2])
  expected = jnp.sum(p * (jnp.log(p) - jnp.log(q)), -1)
  both = mask[:2] * mask[2:]
  assert float(sequences.twin_kl(logits, mask)) == pytest.approx(float(jnp.sum(expected * both) / both.sum()),
                                                                 rel=1e-5)
  grad = jax.grad(sequences.twin_kl)(logits, mask)
  assert float(jnp.abs(grad[2:]).max()) == 0.0 and float(jnp.abs(grad[:2]).max()) > 0  # the twins stay
  assert float(jnp.abs(grad[1, 4:]).max()) == 0.0  # steps without their twin's: no pull


def lengths_of(flights, rows):
  return np.array([len(flights[j]["labels"]) for j in rows if j >= 0])


def _pairs(rng, n_pairs=8, height=48, width=64):
  """In-memory flights of noisy frames and their grey twins (rows n_pairs + i, same labels), whose
  frames show the flight's label as a bright square's position; every step's label is the
  flight's. Returns (flights, each flight's twin row or -1)."""
  flights = [None] * (2 * n_pairs)
  for i in range(n_pairs):
    label, n = int(rng.integers(0, 5)), int(rng.integers(3, 7))
    grey = np.zeros((n, height, width), np.uint8)
    grey[:, 10:30, 2 + 12 * label:12 + 12 * label] = 255
    noisy = np.clip(grey // 2 + rng.integers(0, 128, grey.shape), 0, 255).astype(np.uint8)
    common = {"labels": np.full(n, label, np.int8), "optimal": np.full(n, 1 << label, np.uint8),
              "sensors": np.zeros((n, 3), np.float32), "prev_commands": np.full((n, 2), -1, np.int8)}
    flights[i], flights[n_pairs + i] = {**common, "images": noisy}, {**common, "images": grey}
  return flights, np.concatenate([np.arange(n_pairs, 2 * n_pairs), np.full(n_pairs, -1)])


def test_consistency_brings_each_flights_commands_nearer_its_twins():
  from train_jax import adam, recurrent
  flights, twins = _pairs(np.random.default_rng(2))
  batches = sequences.FlightBatches(flights, 4, twins)
  arch = recurrent.RecurrentArchitecture(height=48, width=64, filters=(4, 4, 4, 4), kernels=(3, 3, 3, 3), hidden=8)
  kl, twin_kl = {}, jax.jit(lambda params, b: sequences.twin_kl(sequences._logits(params, b), b["mask"]))
  for weight in (0.0, 10.0):
    state = adam.init(recurrent.init(jax.random.PRNGKey(0), arch))
    for epoch in range(15):
      for batch in batches.epoch(epoch):
        state, _ = sequences.train_step(state, batch, jnp.ones(5), 0.0, 3e-3, "set", weight)
    kl[weight] = np.mean([float(twin_kl(state.params, b)) for b in batches.epoch(0)])
  assert kl[10.0] < 0.5 * kl[0.0], kl


def test_a_trained_card_names_its_consistency_and_a_file_without_twins_is_refused(tmp_path):
  data = _twins_file(tmp_path / "twins.h5")
  config = train.TrainConfig(epochs=1, patience=1, arch="recurrent", hidden=8, batch=4, consistency=1.5)
  train.fit(config, data, tmp_path / "run")
  assert checkpoint.load_model(tmp_path / "run")[1]["train"]["consistency"] == 1.5
  plain = _without_twins(data, tmp_path / "plain.h5")
  with pytest.raises(dataset.DatasetError, match="holds no flight with its grey twin"):
    train.fit(dataclasses.replace(config, epochs=1), plain, tmp_path / "none")


def test_consistency_needs_the_recurrent_network_and_twins_and_a_dagger_round_passes_it_on(monkeypatch, tmp_path):
  with pytest.raises(ValueError, match="consistency must be non-negative and is for arch 'recurrent'"):
    train.TrainConfig(consistency=1.0)
  with pytest.raises(ValueError, match="consistency must be non-negative"):
    train.TrainConfig(arch="recurrent", consistency=-1.0)
  with pytest.raises(ValueError, match="act on grey twins: they need twins"):
    dagger.DaggerConfig(rounds=1, samples_per_round=10, train=dagger.training(arch="recurrent", consistency=1.0))
  config = dagger.DaggerConfig(rounds=1, samples_per_round=10, oracle="teacher", teacher=str(SHIPPED_MODEL), twins=True,
                               train=dagger.training(arch="recurrent", consistency=2.0, augment=True, lr=3e-4))
  assert config.identity()["train"]["consistency"] == 2.0
  seen = []
  monkeypatch.setattr(train, "fit", lambda c, *args, **kwargs: seen.append(c) or {})
  train.fit_dagger_round(tmp_path / "data.h5", tmp_path / "round_0", None, config)
  assert seen == [config.train] and seen[0].batch_size == 8  # as it is: whole flights, 8 a batch


def test_the_cli_refuses_consistency_without_its_network_twins_or_an_even_batch(tmp_path, capsys):
  data = _twins_file(tmp_path / "twins.h5", n_flights=10)
  out = str(tmp_path / "out")
  capsys.readouterr()
  tied = config_file(tmp_path / "c.json", consistency=1.0)
  assert cli.main(["train", "--data", str(data), "--out", out, "--config", tied]) == 2
  assert cli.main(["train", "--data", str(data), "--out", out, "--arch", "recurrent", "--batch", "3",
                   "--config", tied]) == 2
  assert cli.main(["dagger", "--rounds", "1", "--samples-per-round", "10", "--out", out, "--arch", "recurrent",
                   "--config", config_file(tmp_path / "d.json", train={"consistency": 1.0})]) == 2
  err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error")]
  assert len(err) == 3 and "is for arch 'recurrent'" in err[0], err
  assert "give an even batch, not 3" in err[1] and "need twins" in err[2], err
  assert not (tmp_path / "out").exists()
