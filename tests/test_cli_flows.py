"""Command-line paths a user takes that other tests reach only through the Python API: the shipped
model with no --model, train --resume and early stopping, a whole DAgger run, collect's options."""

import csv
import json
import re

import h5py
import numpy as np
import pytest
from conftest import config_file

from tello_mj import cli
from tello_mj.models import SHIPPED_MODEL
from tello_mj.pipeline import dataset, evaluate
from train_jax import checkpoint
from train_jax.policy import ModelPolicy


def test_default_eval_and_fly_use_the_shipped_model(tmp_path, capsys):
  assert cli.main(["eval", "--flights", "5", "--out", str(tmp_path / "eval")]) == 0
  assert "policy shipped tello-fisheye" in capsys.readouterr().out
  saved = json.loads((tmp_path / "eval" / "flights.json").read_text())
  expected = evaluate.run(evaluate.EvalConfig(flights=5), ModelPolicy(SHIPPED_MODEL, "fisheye"))
  assert saved == [{k: v for k, v in r.items() if k != "seconds"} for r in expected]
  assert json.loads((tmp_path / "eval" / "report.json").read_text())["policy"] == "shipped tello-fisheye"
  assert cli.main(["fly", "--flight", "2", "--out", str(tmp_path / "f.mp4")]) == 0
  log = (tmp_path / "f.log").read_text().splitlines()
  assert log[-1] == f"outcome: {expected[2]['outcome']}" and len(log) == expected[2]["flight_length"] + 1
  assert [line.split()[1] for line in log[:-1]] == [
      ("takeoff", "land", "forward", "cw", "ccw")[a] for a in expected[2]["actions"]]


def test_eval_on_validation_rooms_flies_other_rooms(tmp_path):
  for split in ("test", "validation"):
    assert cli.main(["eval", "--policy", "oracle", "--flights", "3", "--split", split,
                     "--out", str(tmp_path / split)]) == 0
  test, validation = (json.loads((tmp_path / s / "flights.json").read_text()) for s in ("test", "validation"))
  assert [r["start_distance"] for r in test] != [r["start_distance"] for r in validation]
  assert all(r["outcome"] == "landed_on_platform" for r in test + validation)
  assert json.loads((tmp_path / "validation" / "report.json").read_text())["config"]["split"] == "validation"
  assert "seed 0 (validation rooms)" in (tmp_path / "validation" / "report.md").read_text().splitlines()[0]


def _noisy_data(path, seed=1, n_flights=30):
  """Labels unrelated to the images: validation scores wander, so the best epoch is not the last."""
  rng = np.random.default_rng(seed)
  with dataset.DatasetWriter(path, {"fake": True, "camera": {"preset": "fisheye"}}, (120, 160)) as w:
    for i in range(n_flights):
      labels = rng.integers(0, 5, 12).astype(np.int8)
      w.append_flight({"index": i, "bfs_length": 12}, rng.integers(0, 256, (12, 120, 160)).astype(np.uint8),
                      rng.random((12, 3)).astype(np.float32), np.full((12, 2), -1, np.int8), labels)
  return path


def _weights(run):
  params, card = checkpoint.load_model(run)
  return checkpoint.flatten(params), card


def test_train_keeps_the_best_epoch_stops_early_and_resumes(tmp_path, capsys):
  data = _noisy_data(tmp_path / "d.h5", n_flights=16)
  train = ["train", "--data", str(data), "--seed", "0"]
  assert cli.main([*train, "--epochs", "4", "--patience", "4", "--out", str(tmp_path / "four")]) == 0
  history = json.loads((tmp_path / "four" / "history.json").read_text())
  scores = [h["val_macro_f1"] for h in history]
  best = int(np.argmax(scores))  # the first of equal maxima, as training keeps it
  assert len(history) == 4 and best < 3  # the check means something only if the last is not the best
  assert cli.main([*train, "--epochs", str(best + 1), "--patience", "4", "--out", str(tmp_path / "best")]) == 0
  kept, card = _weights(tmp_path / "four")
  at_best, _ = _weights(tmp_path / "best")
  assert card["best_val_macro_f1"] == scores[best]
  for name in kept:
    np.testing.assert_array_equal(kept[name], at_best[name], err_msg=name)
  # Patience 1: training stops after the first epoch that does not improve.
  assert cli.main([*train, "--epochs", "4", "--patience", "1", "--out", str(tmp_path / "short")]) == 0
  short = json.loads((tmp_path / "short" / "history.json").read_text())
  first_worse = next(i for i in range(1, 4) if scores[i] <= max(scores[:i]))
  assert len(short) == first_worse + 1
  # An interrupted run (2 epochs), resumed to 4, ends where the uninterrupted one did.
  assert cli.main([*train, "--epochs", "2", "--patience", "4", "--out", str(tmp_path / "resumed")]) == 0
  capsys.readouterr()
  before = (tmp_path / "resumed" / "checkpoint.npz").read_bytes()
  assert cli.main([*train, "--epochs", "4", "--patience", "4", "--out", str(tmp_path / "resumed")]) == 2
  assert "--resume" in capsys.readouterr().err  # not trained again from scratch over it
  assert (tmp_path / "resumed" / "checkpoint.npz").read_bytes() == before
  assert cli.main([*train, "--epochs", "4", "--patience", "4", "--out", str(tmp_path / "resumed"),
                   "--resume"]) == 0
  assert "trained 4 epochs" in capsys.readouterr().out
  resumed, _ = _weights(tmp_path / "resumed")
  for name in kept:
    np.testing.assert_array_equal(kept[name], resumed[name], err_msg=name)
  assert json.loads((tmp_path / "resumed" / "history.json").read_text())[3]["val_macro_f1"] == scores[3]


def test_dagger_cli_runs_two_rounds(tmp_path, capsys):
  out = tmp_path / "dagger"
  assert cli.main(["dagger", "--rounds", "2", "--samples-per-round", "120", "--epochs", "1",
                   "--config", config_file(tmp_path / "c.json", eval_flights=2), "--out", str(out)]) == 0
  printed = capsys.readouterr().out
  assert "2 rounds, 240 labelled samples" in printed and "round 1:" in printed
  state = json.loads((out / "dagger.json").read_text())
  assert [r["samples"] for r in state["rounds"]] == [120, 240]
  assert (out / "dagger.png").stat().st_size > 1000 and (out / "round_1" / "model.npz").exists()


@pytest.mark.parametrize("options", [["--single-labels"], ["--method", "naive"], ["--goal-radius", "0.2"]])
def test_collect_cli_options(tmp_path, options):
  path = tmp_path / "d.h5"
  assert cli.main(["collect", "--samples", "60", "--out", str(path), *options]) == 0
  with h5py.File(path, "r") as f:
    labels, masks = f["labels"][:].astype(int), f["optimal"][:].astype(int)
    lengths = f["flights"]["n_samples"]
  assert len(labels) == 60
  if options == ["--single-labels"]:
    np.testing.assert_array_equal(masks, 1 << labels)  # only the search's own command
    assert dataset.inspect(path)["config"]["optimal_sets"] is False
  elif options[0] == "--method":
    assert (lengths == 1).all() and not (labels == 0).any()  # one flying pose per flight
    assert dataset.inspect(path)["config"]["method"] == "naive"
    assert np.all((masks >> labels) & 1)
  else:  # the same rooms as a default collection, whose paths the wider goal shortens
    assert dataset.inspect(path)["config"]["goal_radius"] == 0.2
    assert cli.main(["collect", "--samples", "60", "--out", str(tmp_path / "default.h5")]) == 0
    with h5py.File(path, "r") as wide, h5py.File(tmp_path / "default.h5", "r") as tight:
      n = min(len(wide["flights"]), len(tight["flights"])) - 1  # whole flights of both
      a, b = wide["flights"][:n], tight["flights"][:n]
    same = (a["redraws"] == 0) & (b["redraws"] == 0)
    assert same.sum() >= 2 and (a["bfs_length"][same] <= b["bfs_length"][same]).all()
    assert a["bfs_length"][same].sum() < b["bfs_length"][same].sum()


def test_eval_scenes_flies_given_rooms_and_reports_the_unreachable_one(tmp_path, capsys):
  from tello_mj.sim import scene
  from tello_mj.sim.config import RoomConfig
  room = RoomConfig()
  ahead = scene.SceneParams(room=room, platform=scene.Pose2D(2.15, 1.65, 0.0),  # the fast search misses it
                            start=scene.Pose2D(1.65, 1.65, 0.0), obstacles=())
  walls = tuple(scene.Obstacle(x, y, 0.0, size, 0.4) for x, y, size in (
      (1.65, 1.425, (0.5, 0.05, 2.4)), (1.65, 1.875, (0.5, 0.05, 2.4)),
      (1.425, 1.65, (0.05, 0.5, 2.4)), (1.875, 1.65, (0.05, 0.5, 2.4))))
  boxed = scene.SceneParams(room=room, platform=scene.Pose2D(0.5, 0.5, 0.0),
                            start=scene.Pose2D(1.65, 1.65, 0.0), obstacles=walls)
  scene.save_scene(ahead, tmp_path / "ahead.json")
  scene.save_scene(boxed, tmp_path / "boxed.json")
  assert cli.main(["gen-scene", "--seed", "5", "--out", str(tmp_path / "drawn")]) == 0
  files = [str(tmp_path / "ahead.json"), str(tmp_path / "boxed.json"), str(tmp_path / "drawn")]
  assert cli.main(["eval", "--policy", "oracle", "--scenes", *files, "--out", str(tmp_path / "r")]) == 0
  assert re.search(r"unreachable +1 +33\.3%", capsys.readouterr().out)
  flown = json.loads((tmp_path / "r" / "flights.json").read_text())
  assert [r["outcome"] for r in flown] == ["landed_on_platform", "unreachable", "landed_on_platform"]
  assert flown[0]["bfs_length"] == flown[0]["flight_length"] == 8  # the exact search's path
  assert flown[1]["flight_length"] == 0 and flown[1]["bfs_length"] is None
  assert flown[2]["scene_file"] == str(tmp_path / "drawn" / "scene.json")
  with open(tmp_path / "r" / "flights.csv", newline="") as table:
    rows = list(csv.DictReader(table))
  assert [row["scene_file"] for row in rows] == [files[0], files[1], flown[2]["scene_file"]]
  assert [row["optimal_length"] for row in rows] == ["8", "", str(flown[2]["bfs_length"])]
  saved = json.loads((tmp_path / "r" / "report.json").read_text())
  assert saved["counts"]["unreachable"] == 1 and saved["redrawn_rooms"] == 0
  assert "1 of the given rooms has no path" in (tmp_path / "r" / "report.md").read_text()
  capsys.readouterr()
  assert cli.main(["eval", "--policy", "oracle", "--scenes", str(tmp_path / "none.json")]) == 2
  assert "no such scene file" in capsys.readouterr().err
  assert cli.main(["eval", "--policy", "oracle", "--flights", "3", "--scenes", files[0]]) == 2
  assert "not both" in capsys.readouterr().err


def test_eval_reports_the_rooms_it_redrew(tmp_path):
  # Test room 3 of seed 10 is drawn again (a flood fill proves its first draw has no path to the platform).
  assert cli.main(["eval", "--policy", "oracle", "--flights", "4", "--seed", "10", "--out", str(tmp_path)]) == 0
  flown = json.loads((tmp_path / "flights.json").read_text())
  saved = json.loads((tmp_path / "report.json").read_text())
  assert saved["redrawn_rooms"] == sum(r["redraws"] for r in flown) > 0
  n = saved["redrawn_rooms"]
  assert f"{n} random room{'' if n == 1 else 's'} without a path" in (tmp_path / "report.md").read_text()


def test_fly_says_when_it_overwrites_a_video(tmp_path, capsys):
  video = tmp_path / "f.mp4"
  assert cli.main(["fly", "--policy", "oracle", "--fps", "5", "--out", str(video)]) == 0
  assert "overwriting" not in capsys.readouterr().err
  first = video.stat().st_size
  assert cli.main(["fly", "--policy", "oracle", "--fps", "5", "--out", str(video)]) == 0
  assert f"note: overwriting {video}" in capsys.readouterr().err and video.stat().st_size == first
