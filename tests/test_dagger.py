"""DAgger: off-path states labelled by the oracle, and a resume that changes nothing."""

import json

import numpy as np
import pytest
from conftest import config_file

from tello_mj import cli
from tello_mj.oracle.labeller import optimal_set, search
from tello_mj.pipeline import dagger, dataset, searching
from tello_mj.pipeline import flight as flight_loop
from train_jax import train
from train_jax.policy import ModelPolicy

LEARNER = train.dagger_learner()
CONFIG = dagger.DaggerConfig(rounds=2, samples_per_round=120, eval_flights=3, train=dagger.training(epochs=1))


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
  out = tmp_path_factory.mktemp("straight")
  return out, dagger.run(CONFIG, out, LEARNER, log=lambda line: None)


def test_dagger_rounds_add_off_path_states_with_oracle_labels(straight):
  out, state = straight
  assert [r["samples"] for r in state["rounds"]] == [120, 240]
  with dataset.Dataset(out / "data.h5") as data:
    assert data.n_samples == 240
    masks, labels = data.read(np.arange(240))["optimal"], data.labels()
    assert np.all((masks.astype(int) >> labels.astype(int)) & 1)
  with dagger.DaggerFlyer(CONFIG, 1, ModelPolicy(out / "round_0")) as flyer:
    off_path = 0
    for k in range(4):
      flight = flyer(k)
      drone, params = flyer.drone, flyer.stage.params
      # The oracle's own flight from the same start, pose by pose.
      start = flight.poses[0]
      drone.reset(start[:3], start[3])
      oracle, _ = search(drone, params)
      on_path = [(*drone.position, drone.yaw)]
      for action in oracle:
        drone.execute(action)
        on_path.append((*drone.position, drone.yaw))
      on_path = np.array(on_path)
      for pose, label, mask in zip(flight.poses, flight.labels, flight.optimal):
        if np.min(np.abs(on_path - pose[:4]).max(axis=1)) > 1e-6:
          off_path += 1
        drone.teleport(pose[:3], pose[3])
        drone.flying = bool(pose[4])
        path, _ = search(drone, params)
        assert path[0] == label and optimal_set(drone, params, path) == mask
  assert off_path > 0  # the model's own states, which behaviour cloning never sees


def test_resume_after_a_kill_gives_the_same_dagger_json(straight, tmp_path):
  out, state = straight
  first = dagger.run(dagger.DaggerConfig(**{**CONFIG.__dict__, "rounds": 1}), tmp_path, LEARNER, log=lambda line: None)
  assert first["rounds"] == state["rounds"][:1]
  # A kill in the middle of round 1: some of its flights are in the file, no dagger.json entry.
  with dataset.DatasetWriter(tmp_path / "data.h5", {"camera": dict(CONFIG.camera.__dict__),
                                                    "dagger": CONFIG.identity()}, (120, 160)) as w:
    w.append_flight({"index": 99}, np.zeros((7, 120, 160), np.uint8), np.zeros((7, 3), np.float32),
                    np.full((7, 2), -1, np.int8), np.full(7, 2, np.int8))
  resumed = dagger.run(CONFIG, tmp_path, LEARNER, log=lambda line: None)
  assert (tmp_path / "dagger.json").read_text() == (out / "dagger.json").read_text()
  assert resumed == json.loads((out / "dagger.json").read_text())
  assert (tmp_path / "dagger.png").stat().st_size > 1000
  with pytest.raises(ValueError, match="other settings"):
    dagger.run(dagger.DaggerConfig(**{**CONFIG.__dict__, "beta": 0.9}), tmp_path, LEARNER, log=lambda line: None)


def test_a_round_stopped_in_its_training_keeps_its_samples_and_goes_on_from_its_checkpoint(tmp_path):
  import dataclasses

  config = dagger.DaggerConfig(rounds=1, samples_per_round=120, eval_flights=3, train=dagger.training(epochs=2))

  def stopped_after_one_epoch(data, run_dir, previous, round_config):
    train.fit_dagger_round(data, run_dir, previous,
                           dataclasses.replace(round_config, train=dataclasses.replace(round_config.train, epochs=1)))
    raise KeyboardInterrupt  # the kill, after epoch 1's checkpoint

  quiet = lambda line: None  # noqa: E731
  with pytest.raises(KeyboardInterrupt):
    dagger.run(config, tmp_path / "stopped", dagger.Learner(stopped_after_one_epoch, LEARNER.load), log=quiet)
  collected = json.loads((tmp_path / "stopped" / "round_0" / "collected.json").read_text())
  assert collected["samples"] == 120 and not (tmp_path / "stopped" / "dagger.json").exists()
  starts = []
  lines = []
  resumed = dagger.run(config, tmp_path / "stopped", LEARNER, progress=lambda *a: starts.append(a), log=lines.append)
  assert starts == [] and "round 0: its 120 samples are in" in lines[0]  # nothing collected again
  uninterrupted = dagger.run(config, tmp_path / "whole", LEARNER, log=quiet)
  assert resumed == uninterrupted and resumed["rounds"][0]["epochs"] == 2
  timing = json.loads((tmp_path / "stopped" / "dagger_timing.json").read_text())[0]
  assert timing["data_s"] == collected["data_s"] and timing["train_s"] > 0
  # A damaged file's round is collected again: its samples are not all there.
  with dataset.DatasetWriter(tmp_path / "whole" / "data.h5", {"camera": dict(CONFIG.camera.__dict__),
                                                              "dagger": config.identity()}, (120, 160)) as w:
    assert dagger._collected(tmp_path / "whole" / "round_0", w, 0)["samples"] == 120
    w.truncate(2)
    assert dagger._collected(tmp_path / "whole" / "round_0", w, 0) is None and w.n_flights == 0


def test_dagger_cli_errors(tmp_path, capsys):
  assert cli.main(["dagger", "--rounds", "0", "--samples-per-round", "10", "--out", str(tmp_path)]) == 2
  assert cli.main(["dagger", "--rounds", "1", "--samples-per-round", "10", "--config",
                   config_file(tmp_path / "beta.json", beta=2.0), "--out", str(tmp_path / "a")]) == 2
  assert cli.main(["dagger", "--rounds", "1", "--samples-per-round", "10", "--oracle", "searching", "--config",
                   config_file(tmp_path / "half.json", camera={"preset": "half"}), "--out", str(tmp_path / "b")]) == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 3 and "--rounds" in err[0] and "beta must be in [0, 1]" in err[1], err
  assert "oracle 'searching' sees with a single pinhole view" in err[2], err


def test_the_dagger_cli_offers_the_pipeline_s_oracles():
  from tello_mj.cli import dagger as dagger_cli
  from tello_mj.sim import camera
  assert dagger_cli.ORACLES == dagger.ORACLES
  singles = [p for p, views in camera.PRESETS.items() if len(views) == 1]
  assert set(dagger.SEARCHING_PRESETS) == set(singles)


def test_a_full_disk_in_a_round_stops_with_one_line_and_the_rerun_ends_as_uninterrupted(
    straight, tmp_path, monkeypatch, capsys):
  from test_disk_full import _FailingWrites
  out, _ = straight
  args = ["dagger", "--rounds", "2", "--samples-per-round", "120", "--epochs", "1", "--config",
          config_file(tmp_path.parent / f"{tmp_path.name}.json", eval_flights=3), "--out", str(tmp_path)]
  failing = _FailingWrites(monkeypatch, fail_at=9)  # round 0 writes ~6 flights: this is in round 1
  assert cli.main(args) == 2
  err = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
  assert len(err) == 1 and "no space left on device while writing flight" in err[0], err
  assert failing.calls == 9 and len(json.loads((tmp_path / "dagger.json").read_text())["rounds"]) == 1
  monkeypatch.undo()
  assert cli.main(args) == 0
  assert (tmp_path / "dagger.json").read_text() == (out / "dagger.json").read_text()


def test_a_recurrent_learner_flies_dagger_with_its_own_state(tmp_path):
  config = dagger.DaggerConfig(rounds=2, samples_per_round=120, eval_flights=2,
                               train=dagger.training(epochs=1, arch="recurrent", hidden=8, filters=(4, 8, 4, 16)))
  assert CONFIG.identity()["train"]["arch"] == "thesis" and config.identity()["train"]["hidden"] == 8
  assert config.identity()["train"]["filters"] == [4, 8, 4, 16]
  with pytest.raises(ValueError, match="filters must be"):
    dagger.DaggerConfig(rounds=1, samples_per_round=10, train=dagger.training(filters=(8, 16, 8)))
  state = dagger.run(config, tmp_path, LEARNER, log=lambda line: None)
  assert [r["samples"] for r in state["rounds"]] == [120, 240]
  card = json.loads((tmp_path / "round_1" / "model.json").read_text())
  assert card["kind"] == "recurrent" and card["architecture"]["hidden"] == 8 and card["train"]["batch"] == 8
  assert card["architecture"]["filters"] == [4, 8, 4, 16]  # the learner's encoder, as the config names it
  model = ModelPolicy(tmp_path / "round_0")
  with dagger.DaggerFlyer(config, 1, model) as flyer:
    first = flyer(0)
    state_after = np.asarray(model.model.state).copy()  # the learner's GRU state at the flight's end
    again = flyer(0)  # the same flight again: its state started from zero again
  assert first.labels.tolist() == again.labels.tolist() and np.abs(state_after).max() > 1e-3
  np.testing.assert_array_equal(first.images, again.images)
  np.testing.assert_array_equal(np.asarray(model.model.state), state_after)


def test_a_searching_oracle_labels_dagger_with_what_the_camera_showed(tmp_path):
  config = dagger.DaggerConfig(rounds=2, samples_per_round=120, eval_flights=2, oracle="searching",
                               train=dagger.training(epochs=1))
  assert CONFIG.identity()["oracle"] == "optimal" and config.identity()["oracle"] == "searching"
  with pytest.raises(ValueError, match="oracle must be one of"):
    dagger.DaggerConfig(rounds=1, samples_per_round=10, oracle="psychic")
  state = dagger.run(config, tmp_path, LEARNER, log=lambda line: None)
  assert [r["samples"] for r in state["rounds"]] == [120, 240]
  with dataset.Dataset(tmp_path / "data.h5") as data:
    masks, labels = data.read(np.arange(240))["optimal"], data.labels()
    assert np.all((masks.astype(int) >> labels.astype(int)) & 1)
  with dagger.DaggerFlyer(config, 0, None) as flyer:  # round 0: the searching oracle flies alone
    made = flyer(0)
    drone, params = flyer.drone, flyer.stage.params
    replay = searching.SearchingOracle(config.camera)
    flyer.load(params)
    log = flight_loop.fly(flyer, params, replay, config.max_commands, flight=0, keep_images=False)
  assert made.labels.tolist() == log.actions.tolist()  # its labels are the commands it flew
  assert flight_loop.outcome(drone, params, 0.1) == "landed_on_platform"


def test_a_dagger_run_from_a_trained_model_trains_round_0_from_its_weights(straight, tmp_path, capsys):
  import hashlib

  import jax

  from train_jax import checkpoint
  out, _ = straight
  init = out / "round_1"
  starts = []

  def recorded(data_path, run_dir, previous, config):
    starts.append(previous)
    return LEARNER.fit(data_path, run_dir, previous, config)

  config = dagger.DaggerConfig(rounds=1, samples_per_round=120, eval_flights=2, init=str(init),
                               train=dagger.training(epochs=1))
  assert CONFIG.identity()["init"] is None
  assert config.identity()["init"] == hashlib.sha256((init / "model.npz").read_bytes()).hexdigest()
  dagger.run(config, tmp_path / "tuned", dagger.Learner(recorded, LEARNER.load), log=lambda line: None)
  assert [str(p) for p in starts] == [str(init)]

  def distance(a, b):
    return sum(float(np.sum((np.asarray(x) - np.asarray(y)) ** 2)) for x, y in
               zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True))

  start = checkpoint.load_model(init)[0]
  tuned = checkpoint.load_model(tmp_path / "tuned" / "round_0")[0]
  fresh = checkpoint.load_model(out / "round_0")[0]  # the same samples' round 0, from fresh weights
  assert distance(tuned, start) < 0.5 * distance(fresh, start)
  # Another model to start from is another run; a directory without a model says so.
  other = dagger.DaggerConfig(rounds=1, samples_per_round=120, eval_flights=2, init=str(out / "round_0"),
                              train=dagger.training(epochs=1))
  with pytest.raises(ValueError, match="other settings"):
    dagger.run(other, tmp_path / "tuned", LEARNER, log=lambda line: None)
  with pytest.raises(ValueError, match="no trained model there"):
    dagger.DaggerConfig(rounds=1, samples_per_round=10, init=str(tmp_path)).identity()
  # A model of another network: the command line says so before any flight, training at the latest.
  args = ["dagger", "--rounds", "1", "--samples-per-round", "10", "--out", str(tmp_path / "cli")]
  capsys.readouterr()
  assert cli.main([*args, "--init", str(init), "--arch", "recurrent"]) == 2
  assert cli.main([*args, "--init", str(init), "--config",
                   config_file(tmp_path / "narrow.json", train={"filters": [4, 8, 4, 16]})]) == 2
  assert cli.main([*args, "--init", str(tmp_path)]) == 2
  err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error")]
  assert len(err) == 3 and err[0].endswith("is a model with arch thesis; give the same arch"), err
  assert err[1].endswith("is a model with filters 8,16,8,32; give the same filters (or, each, more: the model "
                         "widened)"), err
  assert "no trained model there" in err[2] and not (tmp_path / "cli").exists()
  fresh_recurrent = dagger.DaggerConfig(rounds=1, samples_per_round=120, eval_flights=1, init=str(init),
                                        train=dagger.training(epochs=1, arch="recurrent"))
  with pytest.raises(ValueError, match=r"the model to start from is another network: it has \['"):
    dagger.run(fresh_recurrent, tmp_path / "recurrent", LEARNER, log=lambda line: None)


def test_dagger_continued_from_a_model_flies_it_in_round_0(straight, tmp_path, capsys):
  out, _ = straight
  init = out / "round_1"
  loaded = []

  def recorded_load(run_dir, preset):
    loaded.append(str(run_dir))
    return LEARNER.load(run_dir, preset)

  config = dagger.DaggerConfig(rounds=1, samples_per_round=120, eval_flights=2, init=str(init), init_flies=True,
                               train=dagger.training(epochs=1, lr=1e-4, l2=5e-4))
  assert [config.oracle_share(r) for r in range(3)] == [0.5, 0.25, 0.125]
  assert [CONFIG.oracle_share(r) for r in range(3)] == [1.0, 0.5, 0.25]
  assert CONFIG.identity()["init_flies"] is False and config.identity()["init_flies"] is True
  assert config.identity()["train"]["lr"] == 1e-4 and config.identity()["train"]["l2"] == 5e-4
  state = dagger.run(config, tmp_path / "continued", dagger.Learner(LEARNER.fit, recorded_load),
                     log=lambda line: None)
  assert loaded[0] == str(init) and state["rounds"][0]["beta"] == 0.5  # the model flew round 0
  with dagger.DaggerFlyer(config, 0, ModelPolicy(init)) as flyer:
    first = flyer(0)
  with dataset.Dataset(tmp_path / "continued" / "data.h5") as data:
    assert data.labels()[:len(first.labels)].tolist() == first.labels.tolist()
  card = json.loads((tmp_path / "continued" / "round_0" / "model.json").read_text())
  assert card["train"]["lr"] == 1e-4 and card["train"]["l2"] == 5e-4  # every round trains with them
  with pytest.raises(ValueError, match="init_flies needs init"):
    dagger.DaggerConfig(rounds=1, samples_per_round=10, init_flies=True)
  with pytest.raises(ValueError, match="lr must be positive"):
    dagger.DaggerConfig(rounds=1, samples_per_round=10, train=dagger.training(lr=0.0))
  with pytest.raises(ValueError, match="lr must be positive"):
    train.TrainConfig(lr=-1e-3)
  with pytest.raises(ValueError, match="l2 non-negative, got lr 0.001, l2 -1.0"):
    dagger.DaggerConfig(rounds=1, samples_per_round=10, train=dagger.training(l2=-1.0))
  with pytest.raises(ValueError, match="l2 non-negative, got lr 0.001, l2 nan"):
    train.TrainConfig(l2=float("nan"))
  args = ["dagger", "--rounds", "1", "--samples-per-round", "10", "--out", str(tmp_path / "cli")]
  capsys.readouterr()
  assert cli.main([*args, "--config", config_file(tmp_path / "flies.json", init_flies=True)]) == 2
  assert capsys.readouterr().err.strip().endswith("init_flies needs init (the model that flies round 0)")
  assert cli.main([*args, "--config", config_file(tmp_path / "lr.json", train={"lr": 0})]) == 2
  assert "lr must be positive" in capsys.readouterr().err and not (tmp_path / "cli").exists()


def test_a_teacher_labels_each_state_with_its_command_for_the_rooms_grey_twin(tmp_path, capsys):
  import dataclasses

  from tello_mj.sim.appearance import Appearance
  teacher = "tello_mj/models/tello-fisheye"
  config = dagger.DaggerConfig(rounds=2, samples_per_round=120, eval_flights=1, appearance="random", oracle="teacher",
                               teacher=teacher, train=dagger.training(epochs=1))
  assert CONFIG.identity()["teacher"] is None and config.identity()["teacher"] == dagger.weights_hash(teacher)
  with pytest.raises(ValueError, match="oracle 'teacher' needs teacher"):
    dagger.DaggerConfig(rounds=1, samples_per_round=10, oracle="teacher")
  with pytest.raises(ValueError, match="oracle 'teacher' needs teacher"):
    dagger.DaggerConfig(rounds=1, samples_per_round=10, teacher=teacher)
  state = dagger.run(config, tmp_path / "run", LEARNER, log=lambda line: None)
  assert [r["samples"] for r in state["rounds"]] == [120, 240]
  pilot = ModelPolicy(teacher)
  with dagger.DaggerFlyer(config, 0, None, pilot) as flyer:  # round 0: the teacher flies alone
    made = flyer(0)
    params = flyer.stage.params
    assert params.appearance.family == "random"
    twins = []
    flyer.load(params)
    own = flight_loop.fly(flyer, params, _Twins(pilot, flyer, twins), config.max_commands, flight=0)
    grey = dataclasses.replace(params, appearance=Appearance())
    flyer.load(grey)  # the same room in the grey look: the teacher flies it as it labelled the other
    log = flight_loop.fly(flyer, grey, pilot, config.max_commands, flight=0)
  assert len(made) >= 3 and made.labels.tolist() == log.actions.tolist() == own.actions.tolist()
  assert set(made.optimal.tolist()) <= {1 << a for a in range(5)}  # one command a state
  np.testing.assert_array_equal(made.images, own.images)  # the learner's images: the room's own look
  np.testing.assert_array_equal(np.array(twins), log.images)  # the teacher's: the grey room's
  assert np.abs(made.images.astype(int) - log.images).mean() > 10
  with dataset.Dataset(tmp_path / "run" / "data.h5") as data:
    assert data.labels()[:len(made)].tolist() == made.labels.tolist()
  # Twins: each flight again with the teacher's grey frames, as its own flight of the file.
  twins = dataclasses.replace(config, rounds=1, twins=True)
  assert config.identity()["twins"] is False and twins.identity()["twins"] is True
  with dagger.DaggerFlyer(twins, 0, None, pilot) as flyer:
    paired = flyer(0)
  np.testing.assert_array_equal(paired.images, made.images)
  np.testing.assert_array_equal(paired.twin.images, log.images)
  assert paired.twin.labels.tolist() == made.labels.tolist() and paired.size == 2 * len(made)
  assert paired.twin.record["index"] == made.record["index"] + dagger.TWIN_OFFSET
  dagger.run(twins, tmp_path / "twins", LEARNER, log=lambda line: None)
  with dataset.Dataset(tmp_path / "twins" / "data.h5") as data:
    flights, rows = data.flights, data.read(np.arange(data.n_samples))
    assert 120 <= data.n_samples <= 121 and len(flights) % 2 == 0
    assert (flights["index"][1::2] == flights["index"][::2] + dagger.TWIN_OFFSET).all()  # (unique indices)
    assert (flights["twin_of"][1::2] == flights["index"][::2]).all() and (flights["twin_of"][::2] == -1).all()
    assert (flights["n_samples"][1::2] == flights["n_samples"][::2]).all()
    first, second = (slice(int(f["first_sample"]), int(f["first_sample"] + f["n_samples"])) for f in flights[:2])
    for column in ("labels", "sensors", "prev_commands", "optimal"):
      np.testing.assert_array_equal(rows[column][first], rows[column][second])
    np.testing.assert_array_equal(rows["images"][first], made.images)
    np.testing.assert_array_equal(rows["images"][second], log.images)
  with pytest.raises(ValueError, match="twins needs oracle 'teacher'"):
    dagger.DaggerConfig(rounds=1, samples_per_round=10, twins=True)
  args = ["dagger", "--rounds", "1", "--samples-per-round", "10", "--out", str(tmp_path / "cli")]
  capsys.readouterr()
  assert cli.main([*args, "--oracle", "teacher"]) == 2
  assert cli.main([*args, "--teacher", teacher]) == 2
  assert cli.main([*args, "--oracle", "teacher", "--teacher", str(tmp_path)]) == 2
  assert cli.main([*args, "--oracle", "teacher", "--teacher", teacher, "--config",
                   config_file(tmp_path / "front.json", camera={"preset": "front"})]) == 2
  assert cli.main([*args, "--config", config_file(tmp_path / "twins.json", twins=True)]) == 2
  err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error")]
  assert len(err) == 5 and "needs teacher" in err[0] and "teacher needs it" in err[1], err
  assert "no trained model there" in err[2] and "trained on the 'fisheye' camera" in err[3], err
  assert "twins needs oracle 'teacher'" in err[4], err
  assert not (tmp_path / "cli").exists()


class _Twins(flight_loop.Policy):
  """`model` flying a room on its grey twins (rendered by `rig`), which it keeps in `twins`."""

  def __init__(self, model, rig, twins):
    self.model, self.rig, self.twins = model, rig, twins

  def reset(self) -> None:
    self.model.reset()

  def __call__(self, obs):
    self.twins.append(self.rig.render_grey())
    return self.model(obs._replace(image=self.twins[-1]))
