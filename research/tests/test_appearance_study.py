"""The appearance study: its rows' recipes, its section of docs/research/results.md, and the figures that the
README, docs/research/looks.md and docs/decisions.md quote from its measurement file."""

import argparse
import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _looks_row(validation, default, random, heldout, measured="2026-12-18", restored=False, samples=25000):
  test = {look: {"landed_on_platform": v, "crashed": 0.02} for look, v in
          zip(("default", "random", "heldout"), (default, random, heldout))}
  return {"test": test, "validation": {"landed_on_platform": validation}, "train_s": 600.0, "samples": samples,
          "flights": 1000, "val_flights": 500, "measured": measured, "command": f"run of {measured}",
          "machine": "x86_64", **({"restored": True} if restored else {})}


def test_the_appearance_section_compares_the_augmented_model_and_ships_only_by_validation(monkeypatch):
  from research import appearance_study as study

  rows = {"bc-default-augment": _looks_row(0.80, 0.79, 0.6, 0.55),
          "tello-fisheye-thesis": _looks_row(0.896, 0.895, 0.448, 0.43, "2026-12-14", restored=True, samples=29166),
          "bc-default": _looks_row(0.818, 0.798, 0.376, 0.306, "2026-12-14", restored=True)}
  text = study.section({"version": 1, "rows": rows})
  assert text.index("| tello-fisheye-thesis |") < text.index("| bc-default |") < text.index("| bc-default-augment |")
  assert ("| bc-default-augment | 25,000 | 2026-12-18 | 80.0% | 79.0% / 2.0% | 60.0% / 2.0% | 55.0% / 2.0% | 0.70 "
          "| 10 |") in text and "| tello-fisheye-thesis | 29,166 |" in text
  assert ("`tello-fisheye-thesis`: the thesis network by DAgger (29,166 samples, default looks), shipped before this "
          "study and beside the recurrent pilot since") in text
  assert "`bc-default-augment` against `bc-default`: held-out looks 55.0% vs 30.6%, grey rooms 79.0% vs 79.8%." in text
  assert "2026-12-14, `run of 2026-12-14`" in text and "2026-12-18, `run of 2026-12-18`" in text
  assert "Rows measured on 2026-12-14 were restored" in text
  assert "none, so the shipped model stays the default" in text
  rows["bc-default-augment"]["validation"]["landed_on_platform"] = 0.888  # within a point, whatever the test says
  assert "of the shipped model's (`tello-fisheye-thesis`) 89.6%: `bc-default-augment`." in study.section(
      {"version": 1, "rows": rows})
  ceiling = "recurrent-tuned-teacher-dagger-twins-exposure-heldout-augment"  # trained on held-out looks
  rows[ceiling] = _looks_row(0.95, 0.85, 0.84, 0.83)
  text = study.section({"version": 1, "rows": rows})
  assert (f"- Ceiling: `{ceiling}`, trained on held-out looks, lands 83.0% under them and 85.0% in the grey rooms "
          "(0.98x).") in text and "`-heldout-`: in rooms of held-out looks" in text
  assert "At or past the" not in text and "89.6%: `bc-default-augment`." in text  # neither a target nor a candidate
  del rows[ceiling]
  assert "`-heldout-`" not in study.section({"version": 1, "rows": rows})
  rows["tello-fisheye"] = _looks_row(0.916, 0.888, 0.487, 0.394)  # the default model, when measured, decides
  text = study.section({"version": 1, "rows": rows})
  assert "of the shipped model's (`tello-fisheye`) 91.6%: none, so the shipped model stays the default." in text
  assert text.index("| tello-fisheye |") < text.index("| tello-fisheye-thesis |")
  del rows["tello-fisheye"]
  rows["recurrent-random"] = _looks_row(0.65, 0.65, 0.5, 0.43)
  rows["recurrent-random"]["test"]["heldout"].update(landed_outside=0.013, did_not_land=0.353)
  rows["recurrent-random"]["shared_machine"] = True
  text = study.section({"version": 1, "rows": rows})
  assert "| 0.66 | 10* |" in text and "*: trained while other jobs shared the machine" in text
  assert ("`recurrent-random` under held-out looks: landed outside the platform 1.3%, crashed 2.0%, "
          "did not land 35.3%.") in text
  # A row at another budget: its own key, its own line, compared at its own size only.
  assert study.key("bc-random", 50000) == "bc-random@50000" and study.key("bc-random", 25000) == "bc-random"
  rows["bc-random@50000"] = _looks_row(0.75, 0.74, 0.65, 0.62, samples=50000)
  rows["bc-default@50000"] = _looks_row(0.85, 0.84, 0.40, 0.35, samples=50000)
  text = study.section({"version": 1, "rows": rows})
  assert text.index("| bc-default | 25,000 |") < text.index("| bc-default | 50,000 |") < text.index("| bc-random |")
  assert ("`bc-random` at 50,000 samples against `bc-default` at 50,000 samples: held-out looks 62.0% vs 35.0%"
          in text)
  assert "`bc-random` at 50,000 samples against `bc-default`:" not in text
  assert ("`bc-default` from 25,000 to 50,000 samples: held-out looks 30.6% -> 35.0%, grey rooms 79.8% -> 84.0%, "
          "held-out / default 0.38x -> 0.42x.") in text
  # The shipped model's recipe on random looks: its settings are data, compared with both parents.
  recurrent = {"arch": "recurrent", "augment": True}
  assert study.ROWS["recurrent-search-dagger-random-augment"] == study.Row(
      "dagger", "random", {**recurrent, "oracle": "searching"})
  assert study.ROWS["recurrent-dagger-random"] == study.Row("dagger", "random", {"arch": "recurrent"})
  assert study.ROWS["recurrent-wide-dagger-random-augment"].settings == {**recurrent, "filters": (16, 32, 32, 32)}
  assert study.ROWS["recurrent-tuned-widened-dagger-random-augment"].settings == {
      **recurrent, "init": study.SHIPPED_MODEL, "filters": (8, 16, 32, 32)}
  assert study.ROWS["recurrent-continued-dagger-random-augment"].settings == {
      **recurrent, "init": study.SHIPPED_MODEL, "init_flies": True, "lr": study.CONTINUED_LR}
  assert study.ROWS["recurrent-tuned-widened-teacher-dagger-twins-exposure-random-augment"].settings == {
      **recurrent, "init": study.SHIPPED_MODEL, "oracle": "teacher", "twins": True, "input_norm": "exposure",
      "filters": (8, 16, 32, 32)}
  runs = []
  monkeypatch.setattr(study, "dagger_run", lambda run_dir, samples, epochs, flights, workers, rounds, **settings:
                      runs.append((rounds, settings)) or (run_dir, 0.0))
  args = argparse.Namespace(samples=25000, epochs=1, flights=1, workers=1, out=pathlib.Path("x"))
  study.trained(args, "recurrent-tuned-teacher-dagger-random-augment")
  study.trained(args, "recurrent-tuned-teacher-bc-random-augment")
  study.trained(args, "recurrent-tuned-teacher-bc-twins-random-augment")
  study.trained(args, "recurrent-tuned-teacher-dagger-twins-random-augment")
  study.trained(args, "recurrent-tuned-teacher-bc-twins-consistency-random-augment")
  study.trained(args, "recurrent-tuned-teacher-dagger-twins-lcn-random-augment")
  study.trained(args, "recurrent-tuned-teacher-dagger-twins-lowpass-random-augment")
  study.trained(args, "recurrent-tuned-teacher-dagger-twins-exposure-random-augment")
  study.trained(args, "recurrent-tuned-teacher-dagger-twins-exposure-random-augment-blur")
  study.trained(args, "recurrent-tuned-teacher-dagger-twins-exposure-random-augment-blur-looks")
  for rounds, settings in runs:
    assert settings["oracle"] == "teacher" and settings["teacher"] == str(study.SHIPPED_MODEL) == settings["init"]
    assert settings["appearance"] == "random" and settings["augment"] and settings["arch"] == "recurrent"
  assert [rounds for rounds, _ in runs] == [study.DAGGER_ROUNDS, 1, 1, study.DAGGER_ROUNDS, 1,
                                           *[study.DAGGER_ROUNDS] * 5]  # -bc-: its flights
  assert [settings.get("twins", False) for _, settings in runs] == [False, False] + [True] * 8
  assert [settings.get("consistency", 0.0) for _, settings in runs] == [0.0] * 4 + [study.CONSISTENCY] + [0.0] * 5
  assert [settings.get("input_norm", "none") for _, settings in runs] == ["none"] * 5 + ["local", "lowpass",
                                                                                         *["exposure"] * 3]
  assert [settings.get("augment_blur", 0.0) for _, settings in runs] == [0.0] * 8 + [study.BLUR] * 2
  assert [settings.get("augment_blur_on", "all") for _, settings in runs] == ["all"] * 9 + ["looks"]
  twins = {"recurrent-tuned-teacher-bc-twins-random-augment@50000": _looks_row(0.844, 0.812, 0.674, 0.609,
                                                                               samples=50000),
           "recurrent-tuned-teacher-bc-random-augment": _looks_row(0.80, 0.77, 0.7, 0.66)}
  text = study.section({"version": 1, "rows": {**rows, **twins}})
  assert ("- `recurrent-tuned-teacher-bc-twins-random-augment` at 50,000 samples against "
          "`recurrent-tuned-teacher-bc-random-augment`, the same flights without their twins: held-out looks 60.9% "
          "vs 66.0%, grey rooms 81.2% vs 77.0%, validation 84.4% vs 80.0%.") in text
  assert "`-twins-`: each written again with the teacher's grey-twin frames (`dagger --twins`" in text
  rows["tello-fisheye"] = _looks_row(0.916, 0.888, 0.487, 0.394)
  rows["recurrent-dagger-random-augment"] = _looks_row(0.744, 0.725, 0.682, 0.66)
  rows["recurrent-search-dagger-random-augment"] = _looks_row(0.80, 0.79, 0.75, 0.74)
  text = study.section({"version": 1, "rows": rows})
  assert "`recurrent-search-dagger-*`: by DAgger with the searching oracle, as the shipped model" in text
  assert ("`recurrent-search-dagger-random-augment` against `recurrent-dagger-random-augment`: held-out looks "
          "74.0% vs 66.0%, grey rooms 79.0% vs 72.5%.") in text
  assert ("`recurrent-search-dagger-random-augment` against `tello-fisheye`: held-out looks 74.0% vs 39.4%, "
          "grey rooms 79.0% vs 88.8%.") in text
  rows["recurrent-search-dagger-random-augment@50000"] = _looks_row(0.8, 0.8, 0.8, 0.8, samples=50000)
  text = study.section({"version": 1, "rows": rows})  # the shipped model's 25,000 samples: no comparison at 50,000
  assert "at 50,000 samples against `tello-fisheye`" not in text and "against `tello-fisheye`: held-out" in text
  monkeypatch.setattr(sys, "argv", ["appearance_study.py", "--models", "bc-nothing", "--no-write"])
  try:
    study.main()
  except SystemExit as e:
    assert "unknown model 'bc-nothing'" in str(e)
  else:
    raise AssertionError("an unknown model was accepted")
  from research import brightness_study, look_parts_study
  for other in (look_parts_study, brightness_study):  # (the same rows, the same check)
    monkeypatch.setattr(sys, "argv", ["x.py", "--models", "tello-fisheye,bc-nothing"])
    with pytest.raises(SystemExit, match="unknown model 'bc-nothing'"):
      other.main()


def test_the_look_parts_section_ranks_what_each_part_gives_back_from_both_studies_rows():
  from research import look_parts_study

  looks = {"version": 1, "rows": {"tello-fisheye": _looks_row(0.916, 0.888, 0.487, 0.394),
                                  "bc-random": _looks_row(0.71, 0.704, 0.594, 0.535)}}
  without = {p: {"landed_on_platform": v, "crashed": 0.05} for p, v in
             zip(("surfaces", "lights", "effects", "jitter"), (0.70, 0.45, 0.40, 0.52))}
  study = {"version": 1, "rows": {"tello-fisheye": {"without": without, "flights": 1000, "measured": "2026-12-20",
                                                    "command": "run", "machine": "x86_64"},
                                  "bc-nothing": {"without": without, "flights": 1000, "measured": "2026-12-20",
                                                 "command": "run", "machine": "x86_64"}}}
  text = look_parts_study.section(study, looks)
  assert ("| tello-fisheye | 39.4% / 2.0% | 70.0% / 5.0% | 45.0% / 5.0% | 40.0% / 5.0% | 52.0% / 5.0% "
          "| 88.8% / 2.0% |") in text
  assert ("- `tello-fisheye` lands 49.4 points less under held-out looks than in the grey room; taking one part away "
          "changes that by +30.6 (surfaces), +12.6 (jitter), +5.6 (lights), +0.6 (effects).") in text
  assert "bc-nothing" not in text  # a row the appearance study does not have: nothing to compare it with


def test_appearance_study_rows_name_their_recipe_and_seed():
  import copy

  from research import appearance_study
  from research import looks as study_looks

  rows = appearance_study.ROWS
  blur = rows["recurrent-tuned-dagger-random-augment-blur"]
  assert (blur.look, blur.settings["augment"], blur.settings["augment_blur"]) == ("random", True, appearance_study.BLUR)
  assert "augment_blur" not in rows["recurrent-tuned-dagger-mixed-augment"].settings
  looks = rows["recurrent-tuned-teacher-dagger-twins-exposure-random-augment-blur-looks"].settings
  assert (looks["augment_blur"], looks["augment_blur_on"], looks["twins"]) == (appearance_study.BLUR, "looks", True)
  for look, path in (("darkfloor", study_looks.DARKFLOOR), ("varied", study_looks.VARIED)):
    row = f"recurrent-tuned-teacher-dagger-twins-exposure-{look}-augment"
    assert rows[row].look == path and appearance_study.trained_on_random_looks(row)
  assert not appearance_study.trained_on_random_looks("recurrent-dagger-default")
  ceiling = "recurrent-tuned-teacher-dagger-twins-exposure-heldout-augment"
  assert rows[ceiling].ceiling and not appearance_study.trained_on_random_looks(ceiling + "+seed1")  # never shipped
  assert [name for name, row in rows.items() if row.rounds == 1] == [
      f"recurrent-tuned-teacher-bc-{k}random-augment" for k in ("", "twins-", "twins-consistency-")]
  assert appearance_study.key("dagger-random", 50_000, 1) == "dagger-random@50000+seed1"
  assert appearance_study.folder("dagger-random@50000+seed1") == "dagger-random-50000-seed1"
  study = appearance_study.load(appearance_study.MEASUREMENTS)
  name = "recurrent-tuned-dagger-random-augment"
  again = copy.deepcopy(study["rows"][name]) | {"seed": 1}
  again["test"]["heldout"]["landed_on_platform"] = 0.5
  study["rows"][appearance_study.key(name, appearance_study.SAMPLES, 1)] = again
  looks_row = "recurrent-tuned-teacher-dagger-twins-exposure-random-augment-blur-looks"
  measured = study["rows"].pop(looks_row, again)
  assert "`-augment-blur-looks`" not in appearance_study.section(study)  # a legend only for the rows there
  study["rows"][looks_row] = measured
  text = appearance_study.section(study)
  assert ("`-augment-blur-looks`: the same blur on the drawn looks' flights alone, their grey twins left sharp "
          "(`--augment-blur-on looks`)") in text
  widened = "recurrent-tuned-widened-teacher-dagger-twins-exposure-random-augment"
  assert "`-widened-teacher-`: the teacher's recipe below, so widened" in text and f"| {widened} | 25,000 |" in text
  assert f"- `{widened}` against `recurrent-tuned-teacher-dagger-twins-exposure-random-augment`:" in text
  for row in [k for k in study["rows"] if "-widened-teacher-" in k]:  # (the random looks' and the ceiling's)
    del study["rows"][row]
  assert "`-widened-teacher-`" not in appearance_study.section(study)
  for bc in [k for k in study["rows"] if k.startswith(appearance_study.TEACHER_BC)]:
    del study["rows"][bc]
  text = appearance_study.section(study)  # each legend entry stands on its own rows, not on another's
  assert "`-teacher-bc-`" not in text and "`-twins-`: each written again with the teacher's grey-twin" in text
  assert f"| {name} (seed 1) | 25,000 |" in text and f"| {name} | 25,000 |" in text
  seed0 = study["rows"][name]["test"]
  assert (f"- `{name}` (DAgger seed 1) against DAgger seed 0: held-out looks 50.0% vs "
          f"{100 * seed0['heldout']['landed_on_platform']:.1f}%") in text


def test_appearance_study_lens_rows_train_and_fly_their_camera(monkeypatch, tmp_path):
  import copy

  from research import appearance_study

  name, base = "recurrent-fisheyetrue-dagger-random-augment", "recurrent-dagger-random-augment"
  assert (appearance_study.lens(name), appearance_study.lens(base)) == ("fisheye-true", "fisheye")
  assert not appearance_study.trained_on_random_looks(name)  # another camera: never shipped beside the default
  runs = []
  monkeypatch.setattr(appearance_study, "dagger_run", lambda run, *a, **settings: runs.append(settings) or (run, 1.0))
  args = argparse.Namespace(samples=25_000, epochs=1, flights=10, workers=1, out=tmp_path)
  appearance_study.trained(args, name)
  appearance_study.trained(args, base)
  assert runs[0]["camera"].preset == "fisheye-true" and "camera" not in runs[1]
  assert {k: v for k, v in runs[0].items() if k != "camera"} == runs[1]  # the lens is the only change
  flown = []
  monkeypatch.setattr(appearance_study, "ModelPolicy", lambda model, preset: preset)
  monkeypatch.setattr(appearance_study.evaluate, "run", lambda config, policy, workers: flown.append((config, policy)))
  monkeypatch.setattr(appearance_study.report, "summarize", lambda records, _: {"outcomes": {"landed_on_platform": 1}})
  appearance_study.outcomes(tmp_path, "heldout", 3, "test", 1, tmp_path, preset=appearance_study.lens(name))
  assert flown[0][0].camera.preset == flown[0][1] == "fisheye-true" and flown[0][0].appearance == "heldout"
  study = appearance_study.load(appearance_study.MEASUREMENTS)
  study["rows"][name] = copy.deepcopy(study["rows"][base])
  study["rows"][name]["validation"]["landed_on_platform"] = 0.999  # past every candidate: still not one
  text = appearance_study.section(study)
  assert "`recurrent-fisheyetrue-*`: as `recurrent-dagger-*` through the equidistant lens" in text
  assert f"- `{name}` against `{base}`: held-out looks" in text
  shipping = next(line for line in text.splitlines() if line.startswith("- Shipping"))
  assert name not in shipping
