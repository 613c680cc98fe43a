"""`--augment-blur-on looks`: the augmentation blurs the drawn looks' flights and leaves their grey
twins (dagger --twins) as sharp as the grey room, through train_jax.augment, sequences, train, dagger
and the CLI."""

import dataclasses

import numpy as np
import pytest
from conftest import config_file
from test_consistency import _twins_file, _without_twins

from tello_mj import cli
from tello_mj.models import SHIPPED_MODEL
from tello_mj.pipeline import dagger, dataset
from train_jax import augment, checkpoint, model, sequences, train


def test_sharp_samples_skip_the_blur_alone_and_the_others_see_the_same_draws():
  images = np.random.default_rng(0).integers(0, 256, (6, 2, 12, 16), dtype=np.uint8)
  p = dataclasses.replace(augment.Photometric(), noise=0.0, blur=1.5)
  sharp = np.array([True, False, True, False, False, True])
  blurred = augment.apply(images, np.random.default_rng(3), p)
  mixed = augment.apply(images, np.random.default_rng(3), p, sharp=sharp)
  toned = augment.apply(images, np.random.default_rng(3), dataclasses.replace(p, blur=0.0))  # the same tone curves
  np.testing.assert_array_equal(mixed[~sharp], blurred[~sharp])
  np.testing.assert_array_equal(mixed[sharp], toned[sharp])
  assert not np.array_equal(blurred[sharp], toned[sharp])  # (the blur did act there)
  np.testing.assert_array_equal(augment.apply(images, np.random.default_rng(3), p, sharp=np.zeros(6, bool)), blurred)
  with pytest.raises(ValueError, match="sharp must be 6 bools"):
    augment.apply(images, np.random.default_rng(3), p, sharp=sharp[:5])


def test_marked_flight_batches_keep_the_grey_twins_sharp_and_drop_the_mark(tmp_path):
  data = _twins_file(tmp_path / "twins.h5", n_flights=6)
  p = dataclasses.replace(augment.Photometric.none(), blur=1.5)  # the blur alone
  with dataset.Dataset(data) as d:
    marked = sequences.FlightBatches.read(d, "train", 4, mark_twins=True)
    grey = d.flights["twin_of"][d.split_flights("train")] >= 0
    assert [bool(f[augment.GREY_TWIN].all()) for f in marked.flights] == grey.tolist()
    assert [bool(f[augment.GREY_TWIN].any()) for f in marked.flights] == grey.tolist()  # whole flights
    assert 0 < grey.sum() < len(grey)
    raw = list(marked.epoch(0))  # (the packed column of grey-twin steps still in)
  sharp_steps = blurred_steps = 0
  for out, before in zip(augment.flight_batches(raw, 0, 0, p), raw):
    assert augment.GREY_TWIN not in out and sorted(out) == sorted(set(before) - {augment.GREY_TWIN})
    steps = before["where"] < before["mask"].size  # the real ones, not the packing's
    twin = before[augment.GREY_TWIN].astype(bool) & steps
    np.testing.assert_array_equal(out["images"][twin], before["images"][twin])
    changed = (out["images"] != before["images"]).any(axis=(1, 2))
    assert changed[steps & ~twin].mean() > 0.9  # the drawn looks' steps blurred (a sigma near 0 may not show)
    sharp_steps, blurred_steps = sharp_steps + twin.sum(), blurred_steps + (steps & ~twin).sum()
  assert sharp_steps > 0 and blurred_steps > 0


def test_a_file_without_twins_is_refused_and_training_keeps_the_option_on_its_card(tmp_path):
  data = _twins_file(tmp_path / "twins.h5", n_flights=10)
  config = train.TrainConfig(epochs=1, patience=1, arch="recurrent", hidden=8, batch=4, augment=True, augment_blur=0.8,
                             augment_blur_on="looks")
  train.fit(config, data, tmp_path / "run")
  card = checkpoint.load_model(tmp_path / "run")[1]["train"]
  assert card["augment_blur_on"] == "looks" and card["augment_blur"] == 0.8
  with dataset.Dataset(data) as d:
    arch = model.Architecture()
    assert train._run_identity(dataclasses.replace(config, augment_blur_on="all"), d, arch)["settings"][
        "augment_blur_on"] == "all"
    assert train._run_identity(config, d, arch)["settings"]["augment_blur_on"] == "looks"
  with pytest.raises(dataset.DatasetError, match="holds no grey twin to keep sharp"):
    train.fit(config, _without_twins(data, tmp_path / "alone.h5"), tmp_path / "none")


def test_blur_on_looks_needs_a_blur_the_recurrent_pilot_and_twins_and_a_dagger_round_passes_it_on(monkeypatch,
                                                                                                  tmp_path):
  with pytest.raises(ValueError, match="augment_blur_on must be one of all, looks"):
    train.TrainConfig(augment_blur_on="twins")
  for settings in ({"arch": "recurrent", "augment": True}, {"augment": True, "augment_blur": 0.8}):
    with pytest.raises(ValueError, match="needs augment_blur and arch 'recurrent'"):
      train.TrainConfig(augment_blur_on="looks", **settings)
  shared = {"rounds": 1, "samples_per_round": 10, "oracle": "teacher", "teacher": str(SHIPPED_MODEL)}
  looks = dagger.training(arch="recurrent", augment=True, augment_blur=0.8, augment_blur_on="looks")
  with pytest.raises(ValueError, match="act on grey twins: they need twins"):
    dagger.DaggerConfig(**shared, train=looks)
  config = dagger.DaggerConfig(**shared, twins=True, train=looks)
  assert config.identity()["train"]["augment_blur_on"] == "looks"
  seen = []
  monkeypatch.setattr(train, "fit", lambda c, *args, **kwargs: seen.append(c) or {})
  train.fit_dagger_round(tmp_path / "data.h5", tmp_path / "round_0", None, config)
  assert seen == [config.train]


def test_the_cli_refuses_blur_on_looks_without_its_blur_network_or_twins(tmp_path, capsys):
  data = _twins_file(tmp_path / "twins.h5", n_flights=10)
  out = str(tmp_path / "out")
  capsys.readouterr()
  looks = {"augment": True, "augment_blur_on": "looks"}
  assert cli.main(["train", "--data", str(data), "--out", out, "--config",
                   config_file(tmp_path / "a.json", **looks, augment_blur=0.8)]) == 2
  assert cli.main(["train", "--data", str(data), "--out", out, "--arch", "recurrent", "--config",
                   config_file(tmp_path / "b.json", **looks)]) == 2
  assert cli.main(["dagger", "--rounds", "1", "--samples-per-round", "10", "--out", out, "--arch", "recurrent",
                   "--config", config_file(tmp_path / "c.json", train={**looks, "augment_blur": 0.8})]) == 2
  err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error")]
  assert len(err) == 3 and all("looks" in line for line in err), err
  assert "augment_blur and arch 'recurrent'" in err[0] and "augment_blur and arch 'recurrent'" in err[1], err
  assert "twins" in err[2], err
  assert not (tmp_path / "out").exists()
