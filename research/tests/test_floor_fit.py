"""research/floor_fit_study.py: each DAgger flight's floor drawn again from its seed, the quarters and
scores it groups steps into, and its section and the docs' figures against its measurement file."""

import pathlib

import numpy as np
import pytest

from research import docs, study_common
from research import floor_fit_study as study
from tello_mj.pipeline import dagger, flight
from tello_mj.sim import scene
from tello_mj.sim.config import RoomConfig

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_a_dagger_flights_floor_is_drawn_again_from_its_seed_and_redraws():
  config = {"seed": 3, "appearance": "random", "room": {"size": [3.3, 3.3, 2.5]}}
  round_index, k, redraws = 2, 7, 1
  rng = flight.dagger_rng(3, round_index, k)
  for _ in range(redraws + 1):
    params = scene.sample_scene(RoomConfig(), rng, appearance="random")
  record = {"index": round_index * dagger.ROUND_STRIDE + k, "round": round_index, "redraws": redraws,
            "n_obstacles": len(params.obstacles)}
  grey = 0.299 * params.appearance.surface("floor").rgb[0] + 0.587 * params.appearance.surface("floor").rgb[1] \
      + 0.114 * params.appearance.surface("floor").rgb[2]
  assert study.floor_grey(config, record) == pytest.approx(grey)
  with pytest.raises(AssertionError, match="another room"):  # a record of another room is caught
    study.floor_grey(config, {**record, "n_obstacles": len(params.obstacles) + 1})


def test_steps_are_grouped_by_quarters_of_the_flights_floors_and_scored():
  flights = []
  for floor in (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8):
    labels = np.array([0, 2, 2, 3, 1])
    optimal = np.array([1, 4, 4 | 8, 8, 2], np.uint8)  # the third step: forward or cw both optimal
    predicted = np.array([0, 2, 3, 3, 1]) if floor < 0.5 else np.array([0, 3, 4, 3, 2])
    flights.append((floor, labels, optimal, predicted))
  quarters = study.fitted(flights)
  assert [q["flights"] for q in quarters] == [2, 2, 2, 2] and [q["steps"] for q in quarters] == [10] * 4
  assert quarters[0]["floor"] == [0.1, 0.275] and quarters[-1]["floor"][1] == 0.8
  assert [q["set_accuracy"] for q in quarters] == [1.0, 1.0, 0.4, 0.4]  # (cw for forward-or-cw counts)
  assert quarters[0]["recall"]["forward"] == [2, 4] and quarters[0]["recall"]["land"] == [2, 2]
  assert quarters[-1]["recall"]["forward"] == [0, 4] and quarters[-1]["recall"]["cw"] == [2, 2]
  text = study.section({"version": study.VERSION, "rows": {"m": {"quarters": quarters, "measured": "2026-12-24",
                                                                "command": "run", "machine": "x"}}})
  assert "| 0.10 to 0.28 | 2 | 10 | 100.0% | 100.0% | 50.0% | 100.0% | - |" in text  # (no ccw label: -)


def test_the_section_comes_from_the_measurement_file():
  measured = study_common.load(study.MEASUREMENTS, study.VERSION, None, "run the study")
  begin, end = docs.markers("floor-fit")
  results = docs.RESULTS.read_text()
  assert results[results.index(begin):results.index(end) + len(end)] == study.section(measured)
