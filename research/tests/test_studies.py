"""The study scripts' summaries of flight records (the numbers their tables print)."""

import json
import math
import pathlib
import sys

import pytest

from research import memory_study
from tello_mj import actions

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _record(flight, outcome, commands, length=10, end_distance=1.0):
  return {"flight": flight, "outcome": outcome, "actions": commands, "bfs_length": length,
          "end_distance": end_distance}


def test_turning_runs_and_what_followed_them():
  turns = [actions.CW] * 19  # 19 in a row: past 180 deg
  records = [_record(0, "crashed", [actions.FORWARD] + turns + [actions.FORWARD], end_distance=2.0),
             _record(1, "landed_on_platform", turns + [actions.LAND]),
             _record(2, "crashed", [actions.CW] * 18 + [actions.CCW] * 18, end_distance=0.5),  # never 19 one way
             _record(3, "landed_on_platform", [actions.FORWARD, actions.LAND]),
             _record(4, "unreachable", turns)]
  assert memory_study.overturn(turns) and not memory_study.overturn(records[2]["actions"])
  assert memory_study.overturns(records) == {"share": 0.5, "crashed": 0.5, "landed_on_platform": 0.5,
                                             "crashes_after": 0.5, "crash_distance": 1.25}


def test_buckets_and_view_split():
  records = [_record(0, "landed_on_platform", [], 20), _record(1, "crashed", [], 21),
             _record(2, "landed_on_platform", [], 45), _record(3, "unreachable", [], None)]
  buckets = memory_study.by_length(records)
  assert [b["flights"] for b in buckets] == [1, 1, 0, 1]
  assert buckets[1]["crashed"] == 1.0 and buckets[2]["landed_on_platform"] is None
  view = memory_study.by_view(records, {0: True, 1: True, 2: False, 3: False})
  assert view["in view"] == {"flights": 2, "landed_on_platform": 0.5, "crashed": 0.5}
  assert view["not in view"]["flights"] == 1
  for r, n in zip(records, (0, 0, 3, 0)):
    r["n_obstacles"] = n
  assert memory_study.empty_rooms(records) == {"flights": 3, "landed_on_platform": 1 / 3, "crashed": 1 / 3}
  assert memory_study.empty_rooms(records[2:3])["flights"] == 0


def test_shipping_is_chosen_by_validation_rooms_only():
  def row(method, landed, crashed, test_landed, samples=50_000):
    return {"method": method, "samples": samples, "validation": {"landed_on_platform": landed, "crashed": crashed},
            "test": {"landed_on_platform": test_landed}, "test_metrics": {"set_accuracy": test_landed / 2}}
  rows = {"tello-fisheye-thesis@29166": row("tello-fisheye-thesis", 0.896, 0.03, 0.895, 29_166),
          "a@50000": row("recurrent-64", 0.90, 0.05, 0.80), "b@50000": row("thesis", 0.90, 0.02, 0.70),
          "c@50000": row("history-8", 0.85, 0.0, 0.99)}
  card = lambda key: {"accuracy": 0.5, **rows[key]["test_metrics"]}  # noqa: E731  (a shipped model's metrics.json)
  assert memory_study.shipping(rows, card("tello-fisheye-thesis@29166")) == (
      "Shipping, by the validation rooms alone (landed / crashed): thesis at 50,000 samples (90.0% / 2.0%) lands "
      "more often than the shipped model, tello-fisheye-thesis at 29,166 samples (89.6% / 3.0%): it is the one to "
      "ship.")  # a tie on landings: fewer crashes; the test flights (c) choose nothing
  assert memory_study.shipping(rows, card("b@50000")).endswith(
      "thesis at 50,000 samples (90.0% / 2.0%) lands most often: it is the shipped model, tello_mj/models/"
      "tello-fisheye (the thesis network shipped beside it, tello_mj/models/tello-fisheye-thesis: 89.6% / 3.0%).")
  with pytest.raises(SystemExit, match="matches none"):
    memory_study.shipping(rows, {"set_accuracy": 0.1})


def _per_step(acc, land, other=0.8):
  return {"set_accuracy": acc, "f1": {"takeoff": 1.0, "land": land, "forward": other, "cw": other, "ccw": other},
          "samples": 100}


def test_the_landing_view_section_reports_its_figures_and_concludes_only_what_they_show():
  from research import landing_view_study as study

  assert study.view_row([0, 0, 5, 30, 200]) == {"rooms": 5, "none": 0.4, "few": 0.6, "median": 5.0}
  views = {view: {"rooms": 500, "none": none, "few": 0.1, "median": 200.0}
           for view, none in zip(study.VIEWS, (0.04, 0.105, 0.1, 0.045))}
  flat = {"default": _per_step(0.87, 0.72), "random": _per_step(0.875, 0.7), "heldout": _per_step(0.868, 0.64)}
  falling = {"default": _per_step(0.90, 0.9, 0.83), "random": _per_step(0.81, 0.7), "heldout": _per_step(0.79, 0.6)}
  measured = {"measured": "2026-12-18", "command": "python -m research.landing_view_study", "machine": "x86_64",
              "train_samples": 10000, "epochs": 4, "views": views,
              "per_step": {"tello-fisheye-thesis": falling, "bc-default": falling, "bc-random": flat}}
  text = study.section(measured)
  assert "| random | 10.5% | 10.0% | 200 |" in text and "| random, no jitter | 4.5% |" in text
  assert "| bc-random | 87.0% / 0.72 | 87.5% / 0.70 | 86.8% / 0.64 |" in text
  assert "spans 0.7 points across the three looks, so random looks in training carry" in text
  assert "for 3.0 points less in grey rooms" in text
  assert "random looks cost `land` the most: F1 0.72 for `bc-random` against 0.90 for `bc-default`." in text
  assert "--augment" not in text  # not measured: no bullet
  measured["per_step"]["bc-default-augment"] = {"default": _per_step(0.89, 0.8), "random": _per_step(0.85, 0.7),
                                                "heldout": _per_step(0.838, 0.6)}
  assert ("`train --augment` on the grey rooms' samples: 83.8% under held-out looks against 79.0% without it and "
          "86.8% for `bc-random`, 89.0% in grey rooms against 90.0%: augmenting the images already collected buys "
          "part of") in study.section(measured)
  assert "With memory" not in study.section(measured)
  measured["per_step"]["recurrent-random"] = {"default": _per_step(0.9, 0.8), "random": _per_step(0.89, 0.75),
                                              "heldout": _per_step(0.88, 0.7)}
  text = study.section(measured)
  assert "| recurrent-random | 90.0% / 0.80 | 89.0% / 0.75 | 88.0% / 0.70 |" in text
  assert ("`land` F1 is 0.80 / 0.75 / 0.70 (default / random / held-out) against 0.72 / 0.70 / 0.64 for "
          "`bc-random` on the same samples, its set accuracy 90.0% / 89.0% / 88.0% against 87.0% / 87.5% / 86.8%: "
          "remembering the approach gives back part") in text
  measured["per_step"]["recurrent-random"]["heldout"] = _per_step(0.8, 0.6)
  assert "does not give back" in study.section(measured)
  measured["per_step"]["bc-random"] = falling  # no gain: no such conclusion
  assert "carry" not in study.section(measured)
  assert "wider encoder" not in study.section(measured)
  measured["per_step"]["recurrent-random-wide"] = {"default": _per_step(0.91, 0.85), "random": _per_step(0.9, 0.8),
                                                   "heldout": _per_step(0.83, 0.72)}
  measured["added"] = {"recurrent-random-wide": {"measured": "2026-12-20", "command": "run --models w"}}
  text = study.section(measured)
  assert "Per-step rows `recurrent-random-wide` measured (again) on 2026-12-20 by `run --models w`." in text
  assert "| recurrent-random-wide | 91.0% / 0.85 | 90.0% / 0.80 | 83.0% / 0.72 |" in text
  assert ("A wider encoder (`recurrent-random-wide`): set accuracy 91.0% / 90.0% / 83.0% (default / random / "
          "held-out) against 90.0% / 89.0% / 80.0%, `land` F1 0.85 / 0.80 / 0.72 against 0.80 / 0.75 / 0.60: 3.0 "
          "points more under held-out looks (1.0 in grey rooms), so at this budget the encoder's capacity is part of "
          "what limits") in text
  measured["per_step"]["recurrent-random-wide"]["heldout"] = _per_step(0.805, 0.6)
  assert "the encoder's capacity is not what limits" in study.section(measured)


def test_the_landing_view_study_adds_rows_only_at_its_own_budget(monkeypatch, tmp_path):
  from research import landing_view_study as study

  path = tmp_path / "landing_view.json"
  path.write_text(json.dumps({"version": 1, "train_samples": 10000, "epochs": 4, "views": {}, "per_step": {}}))
  for argv, message in ((["--models", "bc-nothing"], "unknown model 'bc-nothing'"),
                        (["--models", "recurrent-random", "--train-samples", "500"], "10,000 samples and 4 epochs")):
    monkeypatch.setattr(sys, "argv", ["landing_view_study.py", "--measurements", str(path), "--out",
                                      str(tmp_path / "out"), *argv])
    with pytest.raises(SystemExit, match=message):
      study.main()


def test_the_brightness_study_draws_the_evaluators_rooms_again_and_counts_each_quarter_and_blur():
  from research import brightness_study as study
  from tello_mj.pipeline import evaluate, flight
  config = evaluate.EvalConfig(flights=3, split="validation", appearance="random", max_commands=3)
  records = evaluate.run(config, flight.RandomPolicy(), workers=1)
  for record in records:  # the room each flight flew: its obstacles and start
    params = study.room(config, record)
    assert len(params.obstacles) == record["n_obstacles"] and params.appearance.family == "random"
    assert record["start_distance"] == pytest.approx(
        ((params.start.x - params.platform.x) ** 2 + (params.start.y - params.platform.y) ** 2) ** 0.5, abs=1e-4)
  means, grey, blur = study.first_views(config, records)
  assert len(means) == len(grey) == 3 and all(0 < m < 255 for m in means + grey)
  assert means != grey  # a drawn look is not the grey room
  assert blur == [round(study.room(config, r).appearance.effects.blur, 4) for r in records]
  assert all(0 <= b <= 0.8 for b in blur)  # (random looks' largest)
  assert study.first_views(config, records) == (means, grey, blur)  # the same frames again
  bins = study.by_blur([0.0, 0.0, 0.3, 0.4, 0.5, 1.1],
                       ["landed_on_platform", "did_not_land", "landed_on_platform", "crashed", "did_not_land",
                        "landed_on_platform"])
  assert bins == [{"rooms": 2, "landed_on_platform": 0.5, "did_not_land": 0.5},
                  {"rooms": 2, "landed_on_platform": 0.5, "did_not_land": 0.0},  # 0.4 in (0, 0.4]
                  {"rooms": 1, "landed_on_platform": 0.0, "did_not_land": 1.0},
                  {"rooms": 1, "landed_on_platform": 1.0, "did_not_land": 0.0}]
  assert study.by_blur([0.2], ["crashed"])[3] == {"rooms": 0, "landed_on_platform": None, "did_not_land": None}
  quarters = study.by_quarter([10.0, 20.0, 30.0, 40.0, 15.0], [True, False, True, True, False], [10, 15, 25, 35, 40])
  assert quarters == [{"rooms": 2, "landed_on_platform": 0.5}, {"rooms": 1, "landed_on_platform": 0.0},
                      {"rooms": 1, "landed_on_platform": 1.0}, {"rooms": 1, "landed_on_platform": 1.0}]
  measured = {"version": 2, "rooms": {"random": {"flights": 5, "first_view_mean": [10.0, 20.0, 30.0, 40.0, 15.0],
                                                 "grey_twin_mean": [130.0] * 5, "edges": [10, 15, 25, 35, 40],
                                                 "blur": [0.0, 0.0, 0.3, 0.4, 0.5]}},
              "rows": {"m/random": {"model": "m", "look": "random", "flights": 5, "landed_on_platform": 0.6,
                                    "quarters": quarters, "blur": bins, "measured": "2026-12-24", "command": "run",
                                    "machine": "x86_64"}}}
  text = study.section(measured)
  assert "median mean grey level 20, the same views' in the grey room 130" in text
  assert "| m | 60.0% | 50.0% (2) | 0.0% (1) | 100.0% (1) | 100.0% (1) |" in text
  assert "| grey levels 10-15 | grey levels 15-25 | grey levels 25-35 | grey levels 35-40 |" in text
  assert "| model | no blur | blur 0-0.4 px | blur 0.4-0.8 px | blur 0.8-1.2 px |" in text
  assert "| m | 50.0% / 50.0% (2) | 50.0% / 0.0% (2) | 0.0% / 100.0% (1) | 100.0% / 0.0% (1) |" in text
  assert "held-out looks by up to 1.2 px" in text


def test_measurement_files_round_trip_and_say_what_to_do_when_missing_or_old(tmp_path):
  from research import study_common

  path = tmp_path / "m" / "study.json"
  assert study_common.load(path, 1, {"rows": {}}, "redo") == {"version": 1, "rows": {}}
  try:
    study_common.load(path, 1, None, "measure again")
  except SystemExit as e:
    assert "no measurement file; measure again" in str(e)
  else:
    raise AssertionError("a missing file was read")
  study_common.save(path, {"version": 1, "rows": {"a": {"shared_machine": True}}})
  assert not path.with_suffix(".partial").exists()
  study = study_common.load(path, 1, None, "measure again")
  assert study["rows"]["a"]["shared_machine"] and study_common.shared_mark(study["rows"]["a"]) == "*"
  assert study_common.shared_note(study["rows"].values()) == ["", study_common.SHARED_NOTE]
  assert study_common.shared_note([{}]) == []


def test_turns_to_see_the_platform_from_where_the_drone_hovers():
  import numpy as np

  from research import search_study
  from tello_mj.pipeline import evaluate
  from tello_mj.sim import scene
  from tello_mj.sim.rig import Rig

  config = evaluate.EvalConfig(flights=1)
  seen = {}
  with Rig(config.room, config.drone, config.camera) as rig:
    for name, yaw, obstacles in (("ahead", 0.0, ()), ("aside", 2 * math.pi / 3, ()), ("behind", math.pi, ()),
                                 ("walled", 0.0, ((1.75, 1.65, 0.0, (0.1, 3.3, 2.5)),))):  # a wall across the room
      params = scene.SceneParams(room=config.room, platform=scene.Pose2D(2.5, 1.65, 0.0),
                                 start=scene.Pose2D(1.0, 1.65, yaw),
                                 obstacles=tuple(scene.Obstacle(x, y, a, size, 0.4) for x, y, a, size in obstacles))
      rig.load(params)
      rig.drone.execute(actions.TAKEOFF)
      pose = (rig.drone.position.copy(), rig.drone.yaw)
      seen[name] = search_study.turns_to_see(rig)
      assert np.array_equal(rig.drone.position, pose[0]) and abs(rig.drone.yaw - pose[1]) < 1e-12  # left as it was
  assert seen["ahead"] == 0 and seen["walled"] is None
  assert 0 < seen["aside"] < seen["behind"] <= search_study.HEADINGS // 2
  assert [search_study.kind_of(t) for t in (0, 9, 10, 18, None)] == [
      "in view at takeoff", "up to 90 deg of turning away", "90-180 deg of turning away",
      "90-180 deg of turning away", "hidden from the start"]


def test_the_search_section_counts_rooms_and_flights_by_what_the_camera_showed():
  from research import search_study

  study = {"measured": "2026-12-19", "command": "python -m research.search_study", "machine": "x86_64",
           "rooms": {"bfs_length": [10, 12, 20, 24, 30, 40], "turns": [0, 0, 5, 12, None, None],
                     "oracle_blind": [0, 0, 3, 5, 9, None]},
           "pilots": {"a@100": {"outcome": ["landed_on_platform", "crashed", "landed_on_platform", "did_not_land",
                                            "landed_outside", "did_not_land"],
                                "first_seen": [0, 0, 4, None, 2, None]}}}
  assert "![flights in rooms that hide the platform]" not in search_study.section(study)
  assert "the optimal-path oracle never searches." in search_study.section(study)
  study["pilots"][search_study.SEARCHER] = {"outcome": ["landed_on_platform"] * 6, "length": [10, 12, 22, 24, 33, 49],
                                            "first_seen": [0, 0, 5, 12, 7, 20]}
  text = search_study.section(study)
  assert ("`searching-oracle` (tello_mj.pipeline.searching: it knows the room's walls and obstacles but not where the "
          "platform is until its camera shows it) lands in 100.0% of the rooms and 100.0% of those that hide the "
          "platform from the start, and crashes in 0.0%. Its search costs a median 6 commands over the optimal path "
          "there (90th percentile 8, most 9), 0 elsewhere (90th percentile 1)") in text
  assert "`searching-oracle` does, and the memory section's `-search-dagger` rows learn from it." in text
  assert "| searching-oracle | hidden from the start | 2 | 2 | 100.0% | 0 | - |" in text
  study["pilots"]["r-search-dagger@50"] = {"outcome": ["landed_on_platform"] * 5 + ["crashed"], "length": [10] * 6,
                                          "first_seen": [0, 0, 5, 12, 7, None]}
  study["pilots"]["r-dagger@100"] = {"outcome": ["crashed"] * 6, "length": [10] * 6, "first_seen": [0] * 4 + [None] * 2}
  assert ("- `r-search-dagger@50`, taught by `searching-oracle`, lands in 50.0% of the rooms that hide the platform "
          "from the start and sees the platform in 1 of them (taught by the optimal-path oracle: `r-dagger@100` 0.0%; "
          "seen in 0); `searching-oracle` itself lands in 100.0%.") in search_study.section(study)
  for key in (search_study.SEARCHER, "r-search-dagger@50", "r-dagger@100"):
    del study["pilots"][key]
  study["maps"] = {"pilot": "a@100", "rooms": 2}
  text = search_study.section(study)
  assert "`a@100` in the 2 rooms that hide the platform from the start" in text
  assert "![flights in rooms that hide the platform](../img/search_hidden_rooms.png)\n<!-- search:end -->" in text
  assert "| in view at takeoff | 33.3% (n=2) | 11 | 0 | 50.0% (50.0%) |" in text
  assert "| up to 90 deg of turning away | 16.7% (n=1) | 20 | 3 | 100.0% (0.0%) |" in text
  assert "| hidden from the start | 33.3% (n=2) | 35 | 9 | 0.0% (0.0%) |" in text
  assert "| a@100 | in view at takeoff | 2 | 2 | 50.0% | 0 | - |" in text
  assert "| a@100 | hidden from the start | 2 | 1 | 0.0% | 1 | 0.0% |" in text
  assert "out of view in 66.7% of the rooms; turning in place shows it in all but 33.3%" in text
  assert "flies a median 4 commands before it shows where a turn shows it, and 9 where it is hidden" in text
  assert "still have to land in 91.0% of the rooms that hide it from the start to land 97% of all flights" in text
  assert ("`a@100`: where a turn in place shows the platform, it sees it in 1 of 2 flights, a median -1 commands "
          "after the fewest turns that show it, and lands in 100.0% of those. In the rooms that hide it from the "
          "start it sees it in 1 of 2 flights and lands in 0.0% of those, in 0 of the 1 where it never saw it.") in text


def test_the_sampling_study_forgets_each_flight_and_writes_its_rows():
  import numpy as np

  from research import sampling_study
  from tello_mj.models import SHIPPED_MODEL
  from tello_mj.pipeline import flight

  policy = sampling_study.SampledPolicy(SHIPPED_MODEL, 0.5)  # the recurrent pilot: a state between commands
  assert policy.policy.recurrent
  rng = np.random.default_rng(3)
  frames = rng.integers(0, 256, (4, *policy.policy.image_shape), dtype=np.uint8)
  obs = lambda k, step: flight.Observation(frames[step], np.array([0.8, 0.1 * step, step], np.float32),  # noqa: E731
                                           np.array([2, 2]), k, step, None, None)
  def fly(k):
    policy.reset()
    return [policy(obs(k, step)) for step in range(4)], policy.policy.state.copy()
  first, state = fly(0)
  again, state_again = fly(0)
  assert first == again and np.array_equal(state, state_again)  # the same flight twice: nothing carried over
  argmax = sampling_study.SampledPolicy(SHIPPED_MODEL, 0.0)
  argmax.reset()
  z = argmax.policy.logits(frames[:1], np.array([[0.8, 0.0, 0.0]], np.float32), np.array([[2, 2]]))
  argmax.reset()
  assert argmax(obs(0, 0)) == int(np.argmax(z[0]))

  outcome = lambda landed: {"landed_on_platform": landed, "crashed": 0.05, "landed_outside": 0.01,  # noqa: E731
                            "did_not_land": 0.94 - landed}
  study = {"version": 1, "rows": {"tello-fisheye-random validation heldout": {
      "temperatures": [[0, outcome(0.714)], [0.5, outcome(0.724)]], "flights": 500, "split": "validation",
      "appearance": "heldout", "measured": "2026-12-24", "command": "python -m research.sampling_study ...",
      "machine": "x86_64, 2 cores"}}}
  text = sampling_study.section(study)
  assert ("`tello-fisheye-random`, 500 validation flights (seed 0), heldout looks: 2026-12-24, "
          "`python -m research.sampling_study ...` on x86_64, 2 cores.") in text
  assert "| 0 (argmax) | 71.4% | 5.0% | 1.0% | 22.6% |" in text and "| 0.5 | 72.4% | 5.0% | 1.0% | 21.6% |" in text
