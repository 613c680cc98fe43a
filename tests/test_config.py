"""--config: config files of TrainConfig / DaggerConfig fields, checked field by field, and a run's
own record repeating it."""

import json

import pytest
from conftest import Stopped, config_file, stop_at
from test_train import _fake_data

from tello_mj import cli
from tello_mj.pipeline import configs, dagger
from tello_mj.sim.config import CameraConfig
from train_jax import train


def test_a_config_is_built_from_its_fields_with_their_types_checked(tmp_path):
  config = configs.build(train.TrainConfig, {"hidden": 16, "lr": 1, "filters": [4, 8, 4, 16], "augment": True})
  assert config == train.TrainConfig(hidden=16, lr=1.0, filters=(4, 8, 4, 16), augment=True)
  assert configs.build(train.TrainConfig, configs.fields_of(config)) == config  # as a file holds it, and back
  nested = configs.build(dagger.DaggerConfig, {"rounds": 2, "samples_per_round": 10, "camera": {"preset": "front"},
                                               "teacher": None})
  assert nested.camera == CameraConfig(preset="front") and nested.teacher is None
  for fields, message in (({"hiden": 8}, "unknown field 'hiden' of TrainConfig"),
                          ({"epochs": 2.5}, "field 'epochs' must be int"), ({"augment": 1}, "must be bool"),
                          ({"epochs": True}, "must be int"), ({"epochs": 0}, "epochs must be positive")):
    with pytest.raises(configs.ConfigError, match=message):
      configs.build(train.TrainConfig, fields)
  with pytest.raises(configs.ConfigError, match="unknown field 'camera.lens' of CameraConfig"):
    configs.build(dagger.DaggerConfig, {"rounds": 1, "samples_per_round": 1, "camera": {"lens": "x"}})
  (tmp_path / "c.toml").write_text('arch = "recurrent"\nhidden = 8\nfilters = [4, 4, 4, 8]\n')
  assert configs.read(tmp_path / "c.toml") == {"arch": "recurrent", "hidden": 8, "filters": [4, 4, 4, 8]}
  (tmp_path / "run.json").write_text(json.dumps({"kind": "recurrent", "config": {"hidden": 8}}))
  assert configs.read(tmp_path / "run.json") == {"hidden": 8}  # a run's record: its config


def test_a_run_made_with_another_runs_model_json_trains_the_same_config(tmp_path, monkeypatch):
  data = _fake_data(tmp_path / "d.h5", n_flights=20)
  first = config_file(tmp_path / "first.json", arch="recurrent", hidden=8, batch=4, epochs=1, lr=3e-4,
                      filters=[4, 4, 4, 8])
  assert cli.main(["train", "--data", str(data), "--out", str(tmp_path / "a"), "--config", first]) == 0
  card = json.loads((tmp_path / "a" / "model.json").read_text())
  assert card["config"]["hidden"] == 8 and card["config"]["lr"] == 3e-4 and card["kind"] == "recurrent"
  assert card["architecture"]["filters"] == [4, 4, 4, 8] and card["architecture"]["hidden"] == 8
  seen = stop_at(monkeypatch, train, "fit")  # (the card is written from the config fit is given)
  for extra in ([], ["--seed", "3"]):  # the file's config, then an option over it
    with pytest.raises(Stopped):
      cli.main(["train", "--data", str(data), "--out", str(tmp_path / "b"), "--config",
                str(tmp_path / "a" / "model.json"), *extra])
  assert [configs.fields_of(c) for c in seen] == [card["config"], {**card["config"], "seed": 3}]


def test_a_dagger_config_holds_its_rounds_training_and_the_command_line_fills_it(tmp_path, monkeypatch):
  built = configs.build(dagger.DaggerConfig, {"rounds": 1, "samples_per_round": 9, "train": {"arch": "recurrent"}})
  assert built.train == dagger.training(arch="recurrent") and built.train.epochs == 10  # over DAgger's default
  assert built.train.batch_size == 8 and dagger.TRAIN.batch_size == 32  # whole flights for the recurrent pilot
  with pytest.raises(configs.ConfigError, match="unknown field 'train.rounds' of TrainConfig"):
    configs.build(dagger.DaggerConfig, {"rounds": 1, "samples_per_round": 9, "train": {"rounds": 2}})
  seen = stop_at(monkeypatch, dagger, "run")
  file = config_file(tmp_path / "d.json", beta=0.25, train={"hidden": 16, "epochs": 4})
  with pytest.raises(Stopped):
    cli.main(["dagger", "--rounds", "2", "--samples-per-round", "9", "--out", str(tmp_path / "run"), "--config", file,
              "--arch", "recurrent", "--seed", "5", "--epochs", "3"])
  assert seen == [dagger.DaggerConfig(rounds=2, samples_per_round=9, beta=0.25, seed=5,
                                      train=dagger.training(arch="recurrent", hidden=16, epochs=3, seed=5))]
