"""Photometric augmentation of training images (train_jax.augment) and `train --augment`."""

import dataclasses
import json

import numpy as np
import pytest
from conftest import Stopped, config_file, stop_at
from test_train import _fake_data

from tello_mj import cli
from tello_mj.pipeline import dataset
from train_jax import augment, model, train


def _images(shape, seed=0):
  return np.random.default_rng(seed).integers(0, 256, shape, dtype=np.uint8)


def test_no_augmentation_is_the_identity_and_shape_and_dtype_stay():
  for shape in ((4, 12, 16), (3, 2, 12, 16)):  # samples; samples of stacked frames
    images = _images(shape)
    np.testing.assert_array_equal(augment.apply(images, np.random.default_rng(1), augment.Photometric.none()), images)
    out = augment.apply(images, np.random.default_rng(1))
    assert out.shape == images.shape and out.dtype == np.uint8 and not np.array_equal(out, images)
  with pytest.raises(ValueError, match="uint8"):
    augment.apply(images.astype(np.float32), np.random.default_rng(1))
  with pytest.raises(ValueError, match="gain"):
    augment.Photometric(gain=(1.5, 0.6))


def test_tone_curves_rise_from_their_black_to_their_white_level():
  p = augment.Photometric()
  tables = augment.tone_tables(200, np.random.default_rng(0), p).astype(int)
  assert np.all(np.diff(tables, axis=1) >= 0)
  assert tables[:, 0].min() >= 0 and tables[:, 0].max() <= round(255 * p.black[1])
  assert tables[:, 0].std() > 10 and tables[:, -1].std() > 10  # drawn per sample
  bright = augment.tone_tables(200, np.random.default_rng(0), augment.Photometric(gain=(1.0, 1.5))).astype(int)
  assert bright[:, -1].min() >= round(255 * p.white[0])  # a gain of 1 or more reaches the white level


def test_a_samples_frames_share_its_tone_and_the_same_seed_gives_the_same_images():
  frame = _images((1, 1, 12, 16))
  stacked = np.repeat(np.repeat(frame, 3, axis=1), 5, axis=0)  # 5 samples, 3 equal frames each
  out = augment.apply(stacked, np.random.default_rng(2), augment.Photometric(noise=0.0))
  assert all(np.array_equal(out[i, 0], out[i, k]) for i in range(5) for k in (1, 2))
  assert not np.array_equal(out[0], out[1])  # another sample, another curve
  rows = [{"images": _images((8, 12, 16), s), "labels": np.arange(8)} for s in range(3)]
  a, b = list(augment.batches(rows, 7, 2)), list(augment.batches(rows, 7, 2))
  assert all(np.array_equal(x["images"], y["images"]) for x, y in zip(a, b))
  assert not np.array_equal(a[0]["images"], next(augment.batches(rows, 7, 3))["images"])  # another epoch
  assert all(np.array_equal(x["labels"], r["labels"]) for x, r in zip(a, rows))


def test_a_flights_steps_share_its_tone_in_the_recurrent_pilots_batches():
  from train_jax import sequences

  frame = _images((1, 12, 16))
  flights = [{"images": np.repeat(frame, n, axis=0), "sensors": np.zeros((n, 3), np.float32),
              "prev_commands": np.zeros((n, 2), np.int8), "labels": np.zeros(n, np.int64),
              "optimal": np.ones(n, np.uint8)} for n in (3, 5, 2)]
  batch = sequences.pad(flights, 4)
  p = augment.Photometric(noise=0.0)
  out = next(augment.flight_batches([batch], 7, 0, p))["images"]
  per_flight = np.split(out[:10], np.cumsum([3, 5]))
  assert all(np.array_equal(f[0], f[k]) for f in per_flight for k in range(len(f)))  # one curve a flight
  assert not np.array_equal(per_flight[0][0], per_flight[1][0])  # another flight, another curve
  with pytest.raises(ValueError, match="groups"):
    augment.apply(batch["images"], np.random.default_rng(0), p, groups=np.zeros(3, int))


def test_train_augment_is_part_of_the_run(tmp_path, capsys, monkeypatch):
  data = _fake_data(tmp_path / "d.h5")
  with dataset.Dataset(data) as d:
    plain = train._run_identity(train.TrainConfig(), d, model.Architecture())["settings"]
    augmented = train._run_identity(train.TrainConfig(augment=True), d, model.Architecture())["settings"]
  assert plain["augment"] is False and augmented["augment"] is True
  assert cli.main(["train", "--data", str(data), "--out", str(tmp_path / "a"), "--epochs", "1", "--augment"]) == 0
  card = json.loads((tmp_path / "a" / "model.json").read_text())
  assert card["train"]["augment"] is True
  seen = stop_at(monkeypatch, train, "fit")  # (the recurrent pilot trains with augment in test_blur_looks.py)
  with pytest.raises(Stopped):
    cli.main(["train", "--data", str(data), "--out", str(tmp_path / "r"), "--epochs", "1", "--arch", "recurrent",
              "--augment"])
  assert seen[0].augment is True and seen[0].arch == "recurrent" and seen[0].batch_size == 8


def test_dagger_takes_augment_into_its_rounds_and_run_identity(tmp_path, capsys):
  from tello_mj.pipeline.dagger import DaggerConfig, training

  plain = DaggerConfig(rounds=2, samples_per_round=10)
  augmented = DaggerConfig(rounds=2, samples_per_round=10, train=training(augment=True))
  assert plain.identity()["train"]["augment"] is False and augmented.identity()["train"]["augment"] is True
  recurrent = DaggerConfig(rounds=2, samples_per_round=10, train=training(augment=True, arch="recurrent"))
  assert recurrent.identity()["train"] == {**augmented.identity()["train"], "arch": "recurrent", "batch": 8}


def test_a_dagger_round_trains_with_augment(tmp_path):
  from tello_mj.pipeline.dagger import DaggerConfig, training

  data = _fake_data(tmp_path / "d.h5")
  config = DaggerConfig(rounds=1, samples_per_round=10, train=training(epochs=1, augment=True))
  train.fit_dagger_round(data, tmp_path / "round_0", None, config)
  assert json.loads((tmp_path / "round_0" / "model.json").read_text())["train"]["augment"] is True


def test_the_history_network_trains_with_augment(tmp_path):
  data = _fake_data(tmp_path / "d.h5")
  train.fit(train.TrainConfig(epochs=1, arch="history", frames=2, augment=True), data, tmp_path / "h")
  card = json.loads((tmp_path / "h" / "model.json").read_text())
  assert card["train"]["augment"] is True and card["architecture"]["frames"] == 2


def test_blur_smooths_each_frame_on_its_own_and_a_flight_shares_its_sigma():
  p = augment.Photometric.none()
  blurred = dataclasses.replace(p, blur=1.5)
  assert augment.Photometric().blur == 0.0  # `--augment` alone draws no blur: its runs see the images of before
  images = _images((6, 24, 32))
  out = augment.apply(images, np.random.default_rng(4), blurred)
  assert out.shape == images.shape and out.dtype == np.uint8
  roughness = lambda x: np.abs(np.diff(x.astype(int), axis=-1)).mean()  # noqa: E731
  assert roughness(out) < 0.7 * roughness(images)  # random pixels: blur takes out most of their steps
  assert abs(out.astype(float).mean() - images.mean()) < 2.0  # and keeps the mean grey level
  stacked = np.stack([np.zeros((12, 16), np.uint8), np.full((12, 16), 255, np.uint8)])[None]  # black over white
  np.testing.assert_array_equal(augment.apply(stacked, np.random.default_rng(5), blurred), stacked)  # no bleed
  from train_jax import sequences

  frame = _images((1, 12, 16))
  flights = [{"images": np.repeat(frame, n, axis=0), "sensors": np.zeros((n, 3), np.float32),
              "prev_commands": np.zeros((n, 2), np.int8), "labels": np.zeros(n, np.int64),
              "optimal": np.ones(n, np.uint8)} for n in (3, 4)]
  out = next(augment.flight_batches([sequences.pad(flights, 4)], 7, 0, blurred))["images"]
  per_flight = np.split(out[:7], [3])
  assert all(np.array_equal(f[0], f[k]) for f in per_flight for k in range(len(f)))  # one sigma a flight
  assert not np.array_equal(per_flight[0][0], per_flight[1][0]) and not np.array_equal(out[0], frame[0])
  with pytest.raises(ValueError, match="blur"):
    augment.Photometric(blur=-1.0)


def test_augment_blur_is_part_of_the_run_and_needs_augment(tmp_path, capsys):
  from tello_mj.pipeline.dagger import DaggerConfig, training

  data = _fake_data(tmp_path / "d.h5")
  with dataset.Dataset(data) as d:
    plain = train._run_identity(train.TrainConfig(augment=True), d, model.Architecture())["settings"]
    blurred = train._run_identity(train.TrainConfig(augment=True, augment_blur=0.8), d, model.Architecture())
  assert plain["augment_blur"] == 0.0 and blurred["settings"]["augment_blur"] == 0.8
  blurred = DaggerConfig(rounds=1, samples_per_round=10, train=training(augment=True, augment_blur=0.8))
  assert blurred.identity()["train"]["augment_blur"] == 0.8
  for make in (lambda: train.TrainConfig(augment_blur=0.8), lambda: training(augment_blur=0.8)):
    with pytest.raises(ValueError, match="needs augment"):
      make()
  blur = config_file(tmp_path / "blur.json", augment_blur=0.8)
  assert cli.main(["train", "--data", str(data), "--out", str(tmp_path / "n"), "--config", blur]) == 2
  assert "augment_blur" in capsys.readouterr().err and not (tmp_path / "n" / "checkpoint.npz").exists()
  assert cli.main(["train", "--data", str(data), "--out", str(tmp_path / "b"), "--epochs", "1", "--augment",
                   "--config", blur]) == 0  # (the recurrent pilot's blurred run: test_blur_looks.py)
  card = json.loads((tmp_path / "b" / "model.json").read_text())
  assert card["train"]["augment"] is True and card["train"]["augment_blur"] == 0.8
