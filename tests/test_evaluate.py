"""Closed-loop evaluation: outcomes of known policies, reports, the fly video and the CLI."""

import collections
import json
import math
import re

import cv2
import jax
import numpy as np
import pytest

from tello_mj import cli
from tello_mj.pipeline import evaluate, report, video
from tello_mj.pipeline.evaluate import EvalConfig, OraclePolicy, RandomPolicy
from tello_mj.sim import scene
from tello_mj.sim.config import RoomConfig
from train_jax import checkpoint, model

T, L, F, CW, CCW = range(5)


class Forward:
  """Takes off, then flies forward until it hits something."""

  def __call__(self, obs):
    return T if obs.step == 0 else F


class Spin:
  """Takes off, then only turns."""

  def __call__(self, obs):
    return T if obs.step == 0 else CW


class ClumsyOracle:
  """The oracle, but every seventh command is a random one: flights with mixed outcomes."""

  def __init__(self):
    self.oracle = OraclePolicy()

  def __call__(self, obs):
    rng = np.random.default_rng([obs.flight, obs.step, 7])
    if obs.step > 1 and rng.random() < 1 / 7:
      return int(rng.integers(5))
    return self.oracle(obs)


def _outcomes(records):
  return collections.Counter(r["outcome"] for r in records)


@pytest.fixture(scope="module")
def oracle_records():
  return evaluate.run(EvalConfig(flights=30), OraclePolicy())


def test_the_oracle_lands_on_the_platform_in_every_solvable_scene(oracle_records):
  assert _outcomes(oracle_records) == {"landed_on_platform": 30}
  for r in oracle_records:
    assert r["flight_length"] == r["bfs_length"] == len(r["actions"]) == len(r["trajectory"]) - 1
    assert r["end_distance"] < 0.10 and r["refused"] == 0
    assert r["actions"][0] == T and r["actions"][-1] == L


def test_a_random_policy_does_far_worse():
  records = evaluate.run(EvalConfig(flights=30), RandomPolicy())
  assert _outcomes(records)["landed_on_platform"] <= 3


def test_always_forward_crashes_and_only_turning_never_lands():
  forward = evaluate.run(EvalConfig(flights=10), Forward())
  assert _outcomes(forward) == {"crashed": 10}
  spin = evaluate.run(EvalConfig(flights=5), Spin())
  assert _outcomes(spin) == {"did_not_land": 5}
  assert all(r["flight_length"] == 100 for r in spin)


def test_a_refused_command_is_a_counted_no_op():
  class Eager:
    def __call__(self, obs):
      return [F, T, T, L][min(obs.step, 3)]  # forward before takeoff, takeoff while flying

  (r,) = evaluate.run(EvalConfig(flights=1), Eager())
  assert r["refused"] == 2 and r["flight_length"] == 4 and r["outcome"] != "did_not_land"
  assert r["trajectory"][0] == r["trajectory"][1]  # the refused forward did not move the drone
  assert r["trajectory"][2][2] > r["trajectory"][1][2] + 0.9  # the takeoff did
  assert r["trajectory"][3] == r["trajectory"][2]


def test_test_scenes_are_not_collection_scenes_and_reports_redraw_them(oracle_records):
  room = RoomConfig()
  for r in oracle_records[:5]:
    collected = scene.sample_scene(room, np.random.default_rng([0, r["flight"]]))
    tested = report.scene_of(r, room)
    assert tested != collected
    assert len(tested.obstacles) == r["n_obstacles"]
    assert tested.total_obstacle_volume == pytest.approx(r["obstacle_volume"], abs=1e-6)
    p = tested.platform
    assert math.hypot(r["trajectory"][-1][0] - p.x, r["trajectory"][-1][1] - p.y) == pytest.approx(
        r["end_distance"], abs=1e-3)


def test_same_seed_same_report_for_one_and_two_workers(tmp_path):
  config = EvalConfig(flights=16, seed=3)
  one = evaluate.run(config, ClumsyOracle(), workers=1)
  two = evaluate.run(config, ClumsyOracle(), workers=2)
  report.write(one, {"policy": "clumsy"}, tmp_path / "one", config.room)
  report.write(two, {"policy": "clumsy"}, tmp_path / "two", config.room)
  for name in ("report.json", "flights.csv", "flights.json", "report.md"):
    assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "two" / name).read_bytes(), name
  assert len(_outcomes(one)) >= 2  # the check is worth something only with mixed outcomes


def test_report_files_hold_the_flights(tmp_path, oracle_records):
  records = oracle_records + evaluate.run(EvalConfig(flights=6), Forward())
  rep = report.write(records, {"policy": "mixed", "seed": 0}, tmp_path, RoomConfig())
  saved = json.loads((tmp_path / "report.json").read_text())
  assert saved == json.loads(json.dumps(rep))
  assert saved["flights"] == 36
  assert saved["outcomes"]["landed_on_platform"] == pytest.approx(30 / 36)
  assert saved["outcomes"]["crashed"] == pytest.approx(6 / 36)
  assert sum(saved["outcomes"].values()) == pytest.approx(1.0)
  assert saved["within_20_percent_of_bfs"] == 1.0
  groups = saved["by_obstacles"]
  assert [g["obstacles"] for g in groups] == list(range(11))
  assert sum(g["flights"] for g in groups) == 36
  rows = (tmp_path / "flights.csv").read_text().splitlines()
  assert len(rows) == 37 and rows[0].startswith("flight,seed,redraws,n_obstacles")
  assert set(saved["ols"]) == set(report.OLS_TERMS)
  for name in ("outcomes.png", "by_obstacles.png", "distances.png", "lengths.png", "trajectories.png"):
    image = cv2.imread(str(tmp_path / name))
    assert image is not None and image.std() > 20, name  # a drawing, not a blank
    assert f"({name})" in (tmp_path / "report.md").read_text()
  # The scatter plot has the crash colour; the trajectory grid has both outcomes' frames.
  red = np.all(cv2.imread(str(tmp_path / "lengths.png")) == report.COLOURS["crashed"], axis=2)
  assert red.sum() > 6 * 10


def test_ols_recovers_known_coefficients():
  rng = np.random.default_rng(5)
  n = 2000
  x = np.c_[np.ones(n), rng.integers(0, 11, n), rng.uniform(0, 4, n), rng.uniform(0.5, 3, n)]
  beta = np.array([0.9, -0.03, 0.05, -0.1])
  y = x @ beta + rng.normal(0, 0.1, n)
  fit = report.ols(x, y, report.OLS_TERMS)
  expect = np.linalg.lstsq(x, y, rcond=None)[0]
  coef = np.array([fit[k]["coef"] for k in report.OLS_TERMS])
  np.testing.assert_allclose(coef, expect, rtol=1e-10)
  np.testing.assert_allclose(coef, beta, atol=0.02)
  residual = y - x @ expect
  se = np.sqrt(np.diag(residual @ residual / (n - 4) * np.linalg.inv(x.T @ x)))
  np.testing.assert_allclose([fit[k]["std_err"] for k in report.OLS_TERMS], se, rtol=1e-8)
  assert fit["n_obstacles"]["t"] == pytest.approx(coef[1] / se[1])
  assert fit["intercept"]["p"] < 1e-6  # far from zero
  assert report.ols(x[:, :2].repeat(2, axis=1), y, "abcd")["a"]["std_err"] is None  # rank-deficient


def test_fly_video_is_the_evaluated_flight_in_velocity_mode(tmp_path):
  config = EvalConfig(flights=1)
  simple = evaluate.Evaluator(config, OraclePolicy()).flight(0)
  record = video.fly_video(config, OraclePolicy(), 0, tmp_path / "f.mp4", fps=10)
  assert record["actions"] == simple["actions"] and record["outcome"] == "landed_on_platform"
  np.testing.assert_allclose(record["trajectory"], simple["trajectory"], atol=2e-4)
  assert len(record["log"]) == simple["flight_length"]
  capture = cv2.VideoCapture(str(tmp_path / "f.mp4"))
  frames = 0
  while capture.read()[0]:
    frames += 1
  assert frames == record["frames"] > 3 * simple["flight_length"]


# ----------------------------------------------------------------------------------------------
# Command line.


def _error(capsys, argv):
  capsys.readouterr()
  assert cli.main(argv) == 2
  err = capsys.readouterr().err.strip()
  assert len(err.splitlines()) == 1, err
  return err


def test_cli_eval_oracle_writes_a_report(tmp_path, capsys):
  out = tmp_path / "rep"
  assert cli.main(["eval", "--policy", "oracle", "--flights", "4", "--out", str(out)]) == 0
  assert re.search(r"landed on platform +4 +100\.0%", capsys.readouterr().out)
  saved = json.loads((out / "report.json").read_text())
  assert saved["outcomes"]["landed_on_platform"] == 1.0 and saved["policy"] == "oracle"
  assert set(json.loads((out / "timing.json").read_text())["stage_s"]) == {"scene", "render", "policy", "fly"}


def test_cli_eval_and_fly_fly_a_trained_model(tmp_path, capsys):
  arch = model.Architecture()
  params = model.init(jax.random.PRNGKey(0), arch)
  (tmp_path / "m").mkdir()
  checkpoint.save_model(tmp_path / "m", params, {"architecture": arch.to_dict(), "camera": {"preset": "front"}})
  assert cli.main(["eval", "--model", str(tmp_path / "m"), "--flights", "2", "--out", str(tmp_path / "r")]) == 0
  saved = json.loads((tmp_path / "r" / "report.json").read_text())
  assert saved["flights"] == 2 and saved["camera"] == "front"
  assert cli.main(["fly", "--model", str(tmp_path / "m"), "--out", str(tmp_path / "f.mp4")]) == 0
  log = (tmp_path / "f.log").read_text().splitlines()
  assert log[-1].startswith("outcome: ") and (tmp_path / "f.mp4").stat().st_size > 1000
  err = _error(capsys, ["eval", "--model", str(tmp_path / "m"), "--camera", "fisheye", "--flights", "1",
                        "--out", str(tmp_path / "r")])
  assert "front" in err


def test_cli_eval_errors_are_one_line(tmp_path, capsys):
  assert "no model.json" in _error(capsys, ["eval", "--model", str(tmp_path / "none"), "--flights", "1",
                                            "--out", str(tmp_path / "r")])
  bad = tmp_path / "bad"
  bad.mkdir()
  checkpoint.save_model(bad, {"conv": [], "dense": []}, {"architecture": {"filters": [1, 2]}})
  assert "architecture" in _error(capsys, ["eval", "--model", str(bad), "--flights", "1",
                                           "--out", str(tmp_path / "r")])
  assert "--flights" in _error(capsys, ["eval", "--policy", "oracle", "--flights", "0"])
  blocker = tmp_path / "file"
  blocker.write_text("")
  assert "cannot write" in _error(capsys, ["eval", "--policy", "oracle", "--flights", "1",
                                           "--out", str(blocker / "sub")])
  assert ".mp4" in _error(capsys, ["fly", "--policy", "oracle", "--out", str(tmp_path / "f.avi")])


def test_chart_axes_cover_their_data():
  from tello_mj.pipeline import plots
  for hi in (0.7, 2.4, 51, 85, 99.9, 100, 23735):
    ticks = plots._ticks(0.0, hi)
    assert ticks[0] == 0 and ticks[-1] >= hi and len(ticks) <= 8, (hi, ticks)


def test_scatter_y_axis_starts_at_y_min():
  """A point at y_min sits on the plot's bottom edge and one at y_max on its top edge; a point
  below y_min is drawn on the bottom edge, not off the plot."""
  from tello_mj.pipeline import plots
  red, blue = (0, 0, 255), (255, 0, 0)

  def rows_of(image, colour):  # below the legend's row (rows 45-55)
    return 60 + np.flatnonzero(np.all(image[60:] == colour, axis=2).any(axis=1))

  image = plots.scatter([("a", [(10, 70), (20, 100)], red), ("b", [(15, 40)], blue)], "t", "x", "y",
                        y_min=70, y_max=100)
  top, bottom = 70, image.shape[0] - 55  # the plot frame's rows
  assert abs(rows_of(image, red).max() - bottom) <= 4 and abs(rows_of(image, red).min() - top) <= 4
  below = rows_of(image, blue)
  assert abs(below.max() - bottom) <= 4 and below.min() > bottom - 8


def test_a_caption_is_white_text_inside_its_own_black_outline():
  import cv2

  from tello_mj.pipeline import video
  image = np.full((60, 400, 3), 128, np.uint8)
  video.caption(image, "12: forward ok  height 80 cm", (10, 30))
  white, black = np.argwhere((image > 200).all(axis=2)), np.argwhere((image < 60).all(axis=2))
  assert len(white) > 100 and len(black) > len(white)
  (w, h), base = cv2.getTextSize("12: forward ok  height 80 cm", cv2.FONT_HERSHEY_SIMPLEX, 0.6, 1)
  for lo, hi in ((black.min(0), black.max(0)), (white.min(0), white.max(0))):
    assert 10 - 3 <= lo[1] and hi[1] <= 10 + w + 2 and 30 - h - 3 <= lo[0]  # (on OpenCV 5, a thick pass ran past)
  assert (black.min(0) <= white.min(0)).all() and (black.max(0) >= white.max(0)).all()
  assert (black.max(0) - white.max(0) <= 2).all() and (white.min(0) - black.min(0) <= 2).all()
  untouched = np.ones(image.shape[:2], bool)
  untouched[30 - h - 2:30 + base + 2, 8:12 + w] = False  # the text's box and a pixel of outline
  assert (image[untouched] == 128).all()
