"""research/look_factors_study.py: each room's quantities read from its look, the groups of rooms they
make, and its section of docs/research/results.md against its measurement file."""

import pathlib

import numpy as np
import pytest

from research import docs, looks, study_common
from research import look_factors_study as study
from tello_mj.pipeline import evaluate, flight
from tello_mj.sim import appearance, scene
from tello_mj.sim.config import RoomConfig

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _room(family: str, seed: int, n_obstacles: int | None = None) -> scene.SceneParams:
  return scene.sample_scene(RoomConfig(), np.random.default_rng(seed), n_obstacles=n_obstacles, appearance=family)


def test_each_quantity_is_read_from_the_rooms_look():
  params = _room("random", 3, n_obstacles=2)
  look, values = params.appearance, study.factors(params)
  assert set(values) == set(study.FACTORS)
  assert values["lights"] == len(look.lights) and 1 <= values["lights"] <= appearance.MAX_LIGHTS
  assert values["blur sigma (px)"] == round(look.effects.blur, 4)
  assert values["JPEG quality"] == look.effects.jpeg_quality
  assert values["mount tilt, absolute (deg)"] == round(abs(look.tilt_deg), 4)
  assert values["walls' texture"] in appearance.RANDOM_GENERATORS
  assert values["obstacles' texture"] in appearance.RANDOM_GENERATORS
  walls, tint = look.surface("walls").rgb, np.array(look.surface("obstacles").rgb)
  grey = lambda c: 0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2]  # noqa: E731
  by_hand = min(abs(grey(np.clip(tint * (0.55 + o.grey), 0, 1)) - grey(walls)) for o in params.obstacles)
  assert values["obstacles against walls, grey"] == pytest.approx(by_hand, abs=1e-4)
  floor = look.surface("floor").rgb
  assert values["floor less walls, grey"] == pytest.approx(grey(floor) - grey(walls), abs=1e-4)
  held_out = study.factors(_room("heldout", 3, n_obstacles=0))
  assert held_out["walls' texture"] in appearance.HELDOUT_GENERATORS
  assert held_out["obstacles' texture"] is None and held_out["obstacles against walls, grey"] is None
  assert study.factors(_room("random", 3, n_obstacles=2)) == values  # the same room, the same quantities
  varied = [study.factors(_room(looks.VARIED, seed, n_obstacles=2))["floor's texture"] for seed in range(40)]
  assert set(varied) - set(appearance.RANDOM_GENERATORS) <= set(appearance.EXTRA_GENERATORS) and set(varied) & set(
      appearance.EXTRA_GENERATORS)  # the wide bank's ids name their generators


def test_rooms_are_grouped_by_values_and_by_quarters_with_the_undrawn_apart():
  landed = [True, False, True, True, False, True, False, True]
  by_value = study.groups("values", [1, 2, 1, 3, 2, 1, None, 3], landed)
  assert by_value == [{"group": "1", "rooms": 3, "landed_on_platform": 1.0},
                      {"group": "2", "rooms": 2, "landed_on_platform": 0.0},
                      {"group": "3", "rooms": 2, "landed_on_platform": 1.0}]  # (the None room left out)
  quarters = study.groups("quarters", [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0], landed)
  assert [g["rooms"] for g in quarters] == [2, 2, 2, 2]
  assert [g["landed_on_platform"] for g in quarters] == [0.5, 1.0, 0.5, 0.5]
  assert quarters[0]["group"] == "1 to 2.75" and quarters[-1]["group"] == "6.25 to 8"
  with_none = study.groups("quarters+none", [0.0, 0.0, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0], landed)
  assert with_none[0] == {"group": "none", "rooms": 2, "landed_on_platform": 0.5}
  assert sum(g["rooms"] for g in with_none) == 8
  assert study.spread(by_value) == 100.0 and study.spread(quarters) == 50.0


def test_the_section_is_written_from_the_rooms_and_outcomes():
  rooms = {"flights": 4, "factors": {name: [1, 1, 2, 2] for name in study.FACTORS}}
  measured = {"version": study.VERSION, "rooms": {"heldout": rooms},
              "rows": {"m/heldout": {"model": "m", "look": "heldout", "flights": 4, "landed_on_platform": 0.5,
                                     "outcomes": ["landed_on_platform", "crashed", "did_not_land",
                                                  "landed_on_platform"],
                                     "measured": "2026-12-24", "command": "run", "machine": "x86_64"}}}
  measured["rows"]["n/heldout"] = {**measured["rows"]["m/heldout"], "model": "n", "landed_on_platform": 0.25,
                                   "outcomes": ["crashed", "crashed", "crashed", "landed_on_platform"]}
  text = study.section(measured)
  assert ("Held-out looks, 4 rooms; the columns' models and their landings on the platform: 1 `m` 50.0%, "
          "2 `n` 25.0%.") in text
  assert "| quantity | group (rooms) | 1 | 2 |" in text
  assert "| lights | spread | 0.0 | 50.0 |\n| | 1 (2) | 50.0% | 0.0% |\n| | 2 (2) | 50.0% | 50.0% |" in text
  assert "- `n`, widest spreads: lights 50.0 points;" in text
  assert text.startswith(docs.markers("look-factors")[0]) and text.endswith(docs.markers("look-factors")[1])
  assert study.check_models(["tello-fisheye-random", "recurrent-tuned-dagger-random-augment"])
  with pytest.raises(SystemExit, match="unknown model 'nope'"):
    study.check_models(["tello-fisheye", "nope"])


def test_the_look_factors_section_agrees_with_its_measurement_file():
  measured = study_common.load(study.MEASUREMENTS, study.VERSION, None, "run the study")
  begin, end = docs.markers("look-factors")
  text = docs.RESULTS.read_text()
  assert text[text.index(begin):text.index(end) + len(end)] == study.section(measured)
  for row in measured["rows"].values():
    rooms = measured["rooms"][row["look"]]
    assert len(row["outcomes"]) == row["flights"] == rooms["flights"]
    assert row["landed_on_platform"] == round(float(np.mean([o == "landed_on_platform" for o in row["outcomes"]])), 4)
    assert all(len(v) == rooms["flights"] for v in rooms["factors"].values())


def _groups(measured: dict, model: str, look: str, factor: str, outcome: str = "landed_on_platform") -> list[dict]:
  row = measured["rows"][f"{model}/{look}"]
  return study.groups(study.FACTORS[factor][0], measured["rooms"][look]["factors"][factor],
                      [o == outcome for o in row["outcomes"]])


def test_the_measured_again_rooms_are_the_never_landed_dark_ones_and_lights_group_by_count():
  measured = study_common.load(study.MEASUREMENTS, study.VERSION, None, "run the study")
  never = _groups(measured, "tello-fisheye-random", "heldout", "floor's tint, grey", "did_not_land")
  again = measured["again"]["tello-fisheye-random/heldout"]
  assert again["rooms"] == round(never[0]["landed_on_platform"] * never[0]["rooms"])  # (its never-landed rooms)
  lights = [_groups(measured, m, "heldout", "lights")
            for m in ("tello-fisheye-random", "recurrent-tuned-teacher-dagger-twins-random-augment")]
  assert all([g["group"] for g in by_count] == ["1", "2", "3"] for by_count in lights)


def test_the_picture_draws_each_shipped_model_and_look_measured(tmp_path):
  import cv2
  rooms = {"flights": 8, "factors": {name: [None] * 8 for name in study.FACTORS}}
  rooms["factors"]["floor's tint, grey"] = [0.3, 0.35, 0.5, 0.55, 0.6, 0.65, 0.8, 0.9]
  row = {"model": "tello-fisheye-random", "look": "heldout", "flights": 8,
         "outcomes": ["crashed", "did_not_land", "landed_on_platform", "crashed"] + ["landed_on_platform"] * 4}
  measured = {"version": study.VERSION, "rooms": {"heldout": rooms}, "rows": {"tello-fisheye-random/heldout": row}}
  image = cv2.imread(str(study.picture(measured, tmp_path)))
  assert image.shape == (480, 900, 3)
  drawn = np.all(image == study.PICTURED[("tello-fisheye-random", "heldout")], axis=-1)
  assert drawn.sum() > 100  # its line and points
  for other in ("random",):  # no row, no line
    assert not np.all(image == study.PICTURED[("tello-fisheye-random", other)], axis=-1).any()
  shares = [g["landed_on_platform"] for g in study.groups("quarters", rooms["factors"]["floor's tint, grey"],
                                                           [o == "landed_on_platform" for o in row["outcomes"]])]
  assert shares == [0.0, 0.5, 1.0, 1.0]
  cols = np.flatnonzero(drawn[70:].any(axis=0))  # (below the legend)
  assert 60 + (900 - 80) * 0.3 < cols.min() < 60 + (900 - 80) * 0.35  # from the darkest quarter's median, 0.325


class _Spin(flight.Policy):
  """Takes off, then turns on the spot: never lands (picklable, the same in every room)."""

  name = "spin"

  def __call__(self, obs: flight.Observation) -> int:
    return 0 if obs.step == 0 else 3


def test_the_lost_dark_floor_rooms_fly_again_as_drawn_facing_the_platform_and_with_a_light_floor():
  params = _room("heldout", 5, n_obstacles=2)
  turned = study.facing(params)
  to_platform = np.array([params.platform.x - params.start.x, params.platform.y - params.start.y])
  heading = np.array([np.cos(turned.start.yaw), np.sin(turned.start.yaw)])
  assert heading @ to_platform / np.linalg.norm(to_platform) == pytest.approx(1.0)
  assert (turned.start.x, turned.start.y, turned.obstacles, turned.appearance) == (
      params.start.x, params.start.y, params.obstacles, params.appearance)
  light = study.light_floor(params)
  assert light.appearance.surface("floor") == appearance.Surface(params.appearance.surface("floor").texture,
                                                                  study.LIGHT_FLOOR)
  for name in appearance.SURFACES[1:]:
    assert light.appearance.surface(name) == params.appearance.surface(name)
  assert (light.start, light.appearance.effects, light.appearance.lights) == (
      params.start, params.appearance.effects, params.appearance.lights)
  rooms = {"factors": {study.FLOOR: [0.1, 0.2, 0.9, 0.8, 0.15, 0.7, 0.6, 0.5]}}
  row = {"outcomes": ["did_not_land", "crashed", "did_not_land", "did_not_land", "landed_on_platform", "crashed",
                      "crashed", "crashed"]}
  assert study.lost_rooms(rooms, row) == [0]  # (the darkest two: 0.1 never landed, 0.15 landed)
  config = evaluate.EvalConfig(flights=2, split="validation", appearance="heldout", max_commands=3)
  records = evaluate.run(config, _Spin(), workers=1)
  rooms = {"redraws": [r["redraws"] for r in records], "factors": {study.FLOOR: [0.3, 0.6]}}
  again = study.fly_again(config, rooms, {"outcomes": [r["outcome"] for r in records]}, _Spin(), workers=1)
  assert [r["outcome"] for r in records] == ["did_not_land"] * 2
  assert again == {"rooms": 1, "ways": {way: {"landed_on_platform": 0, "did_not_land": 1} for way in study.AGAIN}}
  measured = {"version": study.VERSION, "rooms": {"heldout": {"flights": 2, "factors": {
      name: [0.3, 0.6] for name in study.FACTORS}}}, "rows": {"m/heldout": {
          "model": "m", "look": "heldout", "flights": 2, "landed_on_platform": 0.0, "outcomes": ["did_not_land"] * 2,
          "measured": "2026-12-24", "command": "run", "machine": "x86_64"}},
      "again": {"m/heldout": {**again, "measured": "2026-12-24", "command": "run --again", "machine": "x86_64"}}}
  text = study.section(measured)
  assert "| model | rooms | as drawn | facing the platform | light floor |\n|---|---:|---:|---:|---:|\n" in text
  assert "| `m` | 1 | 0 / 1 | 0 / 1 | 0 / 1 |" in text and "`run --again`" in text


def test_a_quantity_a_file_lacks_is_read_from_its_rooms_drawn_again():
  config = evaluate.EvalConfig(flights=3, split=study.SPLIT, appearance="random")
  drawn = [study.factors(study.brightness_study.room(config, {"flight": k, "redraws": 0})) for k in range(3)]
  rooms = {"flights": 3, "redraws": [0, 0, 0],
           "factors": {f: [d[f] for d in drawn] for f in study.FACTORS if f != "floor less walls, grey"}}
  filled = study.with_every_factor(rooms, "random")
  assert filled["factors"]["floor less walls, grey"] == [d["floor less walls, grey"] for d in drawn]
  assert len({v for v in filled["factors"]["floor less walls, grey"]}) == 3  # three rooms, three looks


