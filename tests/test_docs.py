"""Numbers in the docs that are generated from other tables stay in step with them."""

import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))

import results_summary  # noqa: E402

import docs  # noqa: E402


def test_the_results_summary_is_generated_from_the_tables_below_it():
  text = docs.RESULTS.read_text()
  assert text.index("<!-- summary:begin -->") < text.index("<!-- shipped:begin -->")
  current = results_summary.section(text, "summary") + docs.markers("summary")[1]
  assert current == results_summary.summary(text)
  landed, crashed = results_summary.card_outcomes("tello-fisheye")[:2]
  assert f"| **{landed}** | **{crashed}** |" in current  # the shipped model's row, as its card


def test_the_memory_section_is_written_from_its_measurement_file(tmp_path):
  sys.path.insert(0, str(ROOT / "studies"))
  import memory_study

  study = memory_study.load(memory_study.MEASUREMENTS)
  assert study["rows"]["thesis@25000"]["test"]["landed_on_platform"] == 0.798
  begin, end = docs.markers("memory")
  text = docs.RESULTS.read_text()
  assert text[text.index(begin):text.index(end) + len(end)] == memory_study.section(
      study, memory_study.picture_text(study))
  (tmp_path / "old.json").write_text('{"version": 0, "rows": {}}')
  try:
    memory_study.load(tmp_path / "old.json")
  except SystemExit as e:
    assert "version 0" in str(e) and "measure its rows again" in str(e)
  else:
    raise AssertionError("an old measurement file was read")


def test_the_landing_view_section_and_the_looks_page_agree_with_its_measurement_file():
  sys.path.insert(0, str(ROOT / "studies"))
  import landing_view_study

  study = landing_view_study.load(landing_view_study.MEASUREMENTS)
  begin, end = docs.markers("landing-view")
  text = docs.RESULTS.read_text()
  assert text[text.index(begin):text.index(end) + len(end)] == landing_view_study.section(study)
  hidden = {look: f"{100 * study['views'][look]['none']:.1f}%" for look in ("random", "default")}
  looks = docs.prose("docs/looks.md")
  assert f"hides it in {hidden['random']} of the rooms against {hidden['default']} in the grey room" in looks
  land = {name: f"{study['per_step'][name]['heldout']['f1']['land']:.2f}" for name in ("recurrent-random", "bc-random")}
  assert f"under held-out looks {land['recurrent-random']} against {land['bc-random']})" in looks


def test_the_appearance_section_is_written_from_its_measurement_file():
  sys.path.insert(0, str(ROOT / "studies"))
  import appearance_study

  from train_jax import contrast

  study = appearance_study.load(appearance_study.MEASUREMENTS)
  share = appearance_study.held_out_ratio
  assert study["rows"]["tello-fisheye-thesis"]["test"]["heldout"]["landed_on_platform"] == 0.43
  begin, end = docs.markers("appearance")
  text = docs.RESULTS.read_text()
  assert text[text.index(begin):text.index(end) + len(end)] == appearance_study.section(study)
  landed = {name: {look: f"{100 * row['test'][look]['landed_on_platform']:.1f}%" for look in ("default", "heldout")}
            for name, row in study["rows"].items()}
  readme = docs.prose("README.md")
  looks = docs.prose("docs/looks.md")
  shipped, thesis = landed["tello-fisheye"], landed["tello-fisheye-thesis"]
  assert (f"({shipped['default']} -> {shipped['heldout']}; the thesis network shipped beside it {thesis['default']} "
          f"-> {thesis['heldout']})") in readme
  random = f"{100 * study['rows']['tello-fisheye']['test']['random']['landed_on_platform']:.1f}%"
  assert f"lands {random} of the same test flights, under held-out looks {shipped['heldout']};" in readme
  searching, flown = study["rows"]["recurrent-search-dagger-random-augment"]["test"], landed[
      "recurrent-search-dagger-random-augment"]
  assert (f"with `--augment` does worse at 25,000 samples: {flown['heldout']} and {flown['default']} "
          f"({share(searching):.2f}x); it runs out of commands in "
          f"{100 * searching['heldout']['did_not_land']:.1f}% of the held-out rooms") in looks
  for name in ("recurrent-dagger-random-augment", "recurrent-dagger-random-augment@50000",
               "recurrent-tuned-dagger-random-augment"):
    assert f"{landed[name]['heldout']} and {landed[name]['default']} (0.9" in looks
  tuned, more = (study["rows"][f"recurrent-tuned-dagger-random-augment{size}"] for size in ("", "@50000"))
  flown = landed["recurrent-tuned-dagger-random-augment@50000"]
  assert (f"on 50,000 it lands no more, {flown['heldout']} and {flown['default']} "
          f"({share(more['test']):.2f}x; validation {100 * more['validation']['landed_on_platform']:.1f}% against "
          f"{100 * tuned['validation']['landed_on_platform']:.1f}%)") in looks
  searched, flown = (study["rows"]["recurrent-tuned-search-dagger-random-augment"]["test"],
                     landed["recurrent-tuned-search-dagger-random-augment"])
  assert (f"searching oracle as well, it flies the grey room a little better ({flown['default']}) but lands "
          f"{flown['heldout']} under held-out looks ({share(searched):.2f}x), running out of commands in "
          f"{100 * searched['heldout']['did_not_land']:.1f}% of them") in looks
  mixed = landed["recurrent-tuned-dagger-mixed-augment"]
  assert f"keeps more of the grey room ({mixed['default']}) but lands {mixed['heldout']} under held-out" in looks
  blurred, sharp = study["rows"]["recurrent-tuned-dagger-random-augment-blur"]["test"], study["rows"][
      "recurrent-tuned-dagger-random-augment"]["test"]
  ratio = share(blurred)
  assert ratio >= appearance_study.TARGET > share(sharp)
  assert all(blurred[k]["landed_on_platform"] < sharp[k]["landed_on_platform"] for k in sharp)
  flown = landed["recurrent-tuned-dagger-random-augment-blur"]
  assert (f"takes it past the 0.95x target once, {flown['heldout']} and {flown['default']} ({ratio:.2f}x), but only by "
          f"landing less everywhere than without the blur (it runs out of commands in "
          f"{100 * blurred['heldout']['did_not_land']:.1f}% of the held-out rooms against "
          f"{100 * sharp['heldout']['did_not_land']:.1f}%)") in looks
  again = study["rows"]["recurrent-tuned-dagger-random-augment-blur+seed1"]["test"]
  ratio = share(again)
  assert ratio < appearance_study.TARGET
  seed1 = landed["recurrent-tuned-dagger-random-augment-blur+seed1"]
  assert (f"from another DAgger seed lands {seed1['heldout']} and {seed1['default']} ({ratio:.2f}x): one run's "
          "ratio is not its recipe's") in looks
  sharp1 = study["rows"]["recurrent-tuned-dagger-random-augment+seed1"]["test"]
  flown1 = landed["recurrent-tuned-dagger-random-augment+seed1"]
  assert (f"(without the blur, seed 1 lands {flown1['heldout']} and {flown1['default']}, "
          f"{share(sharp1):.2f}x)") in looks
  continued = study["rows"]["recurrent-continued-dagger-random-augment"]["test"]
  flown = landed["recurrent-continued-dagger-random-augment"]
  assert (f"does worse, {flown['heldout']} and {flown['default']} "
          f"({share(continued):.2f}x), "
          f"running out of commands in {100 * continued['heldout']['did_not_land']:.1f}% of the held-out "
          "rooms") in looks
  rows = study["rows"]
  teacher, alone, twins = (rows[f"recurrent-tuned-teacher-{k}"] for k in
                           ("dagger-random-augment", "bc-random-augment", "bc-twins-random-augment@50000"))
  oracle = rows["recurrent-tuned-dagger-random-augment"]
  pct = lambda row, look, what="landed_on_platform": f"{100 * row['test'][look][what]:.1f}%"  # noqa: E731
  assert (f"(random looks, `--augment`, 25,000 samples) lands {pct(teacher, 'heldout')} and {pct(teacher, 'default')} "
          f"({share(teacher['test']):.2f}x; with the optimal-path oracle {pct(oracle, 'heldout')} and "
          f"{pct(oracle, 'default')}) and crashes less ({pct(teacher, 'heldout', 'crashed')} under held-out looks "
          f"against {pct(oracle, 'heldout', 'crashed')})") in looks
  assert (f"the teacher's own flights alone (25,000 samples, one round) land {pct(alone, 'heldout')} and "
          f"{pct(alone, 'default')} ({share(alone['test']):.2f}x)") in looks
  val = lambda row: row["validation"]["landed_on_platform"]  # noqa: E731
  grey = lambda row: row["test"]["default"]["landed_on_platform"]  # noqa: E731
  held = lambda row: row["test"]["heldout"]["landed_on_platform"]  # noqa: E731
  assert val(twins) > val(alone) and grey(twins) > grey(alone)
  assert (f"({100 * val(twins):.1f}% of the validation rooms against {100 * val(alone):.1f}% without the twins, "
          f"{pct(twins, 'default')} of the test rooms against {pct(alone, 'default')}) for about the same under "
          f"held-out looks ({pct(twins, 'heldout')} against {pct(alone, 'heldout')}; {share(twins['test']):.2f}x), "
          f"still {100 * (val(rows['tello-fisheye']) - val(twins)):.1f} points short") in looks
  paired = rows["recurrent-tuned-teacher-dagger-twins-random-augment"]
  others = [r for k, r in rows.items() if not k.startswith("tello-fisheye") and r is not paired and "default" not in k
            and r["measured"] <= paired["measured"]]  # ("before it")
  assert val(paired) > max(map(val, others))  # (of random looks, or half)
  assert grey(paired) > max(grey(r) for r in others if r["samples"] == paired["samples"])  # "at that budget"
  assert (f"{100 * val(paired):.1f}% of the validation rooms, {100 * (val(rows['tello-fisheye']) - val(paired)):.1f} "
          f"points short of the shipped model's, and {pct(paired, 'default')} of the test rooms against "
          f"{pct(teacher, 'default')} without the twins, for {pct(paired, 'heldout')} under held-out looks against "
          f"{pct(teacher, 'heldout')} ({share(paired['test']):.2f}x)") in looks
  again = rows["recurrent-tuned-teacher-dagger-twins-random-augment+seed1"]
  assert (f"from another DAgger seed, {100 * val(again):.1f}% of the validation rooms, {pct(again, 'heldout')} and "
          f"{pct(again, 'default')} ({share(again['test']):.2f}x)") in looks
  doubled = rows["recurrent-tuned-teacher-dagger-twins-random-augment@50000"]
  assert grey(doubled) - grey(paired) < 0.01 < held(doubled) - held(paired)  # "buys held-out looks, not the grey room"
  assert (f"On 50,000 samples (twice the flights) it lands {pct(doubled, 'heldout')} under held-out looks and "
          f"{pct(doubled, 'default')} in the grey room ({share(doubled['test']):.2f}x), but {100 * val(doubled):.1f}% "
          "of the validation rooms") in looks
  blurred = rows["recurrent-tuned-teacher-dagger-twins-random-augment-blur"]
  assert grey(blurred) < grey(paired) and held(blurred) > held(paired)  # "the other way"
  assert (f"(`--augment-blur 0.8`, 25,000 samples) trades the other way once more: {pct(blurred, 'heldout')} and "
          f"{pct(blurred, 'default')} ({share(blurred['test']):.2f}x), {100 * val(blurred):.1f}% of the validation "
          "rooms") in looks
  blurred2 = rows["recurrent-tuned-teacher-dagger-twins-random-augment-blur@50000"]
  # "gets back some of the grey room", "no more than without the blur"
  assert grey(blurred2) > grey(blurred) and held(blurred2) <= held(doubled)
  assert (f"on 50,000 samples the blurred recipe gets back some of the grey room, {pct(blurred2, 'default')} "
          f"({100 * val(blurred2):.1f}% of the validation rooms), but lands {pct(blurred2, 'heldout')} under held-out "
          f"looks ({share(blurred2['test']):.2f}x), no more than without the blur at that budget") in looks
  normalised = rows["recurrent-tuned-teacher-dagger-twins-lcn-random-augment"]
  assert all(normalised["test"][k]["landed_on_platform"] < paired["test"][k]["landed_on_platform"]
             for k in paired["test"]) and val(normalised) < val(paired)  # "worse on every look"
  assert (f"(`--input-norm local`, 25,000 samples) does worse on every look, {pct(normalised, 'heldout')} under "
          f"held-out looks and {pct(normalised, 'default')} in the grey room ({share(normalised['test']):.2f}x; "
          f"{100 * val(normalised):.1f}% of the validation rooms)") in looks
  low = rows["recurrent-tuned-teacher-dagger-twins-lowpass-random-augment"]
  low_again = rows["recurrent-tuned-teacher-dagger-twins-lowpass-random-augment+seed1"]
  assert abs(held(low) - held(paired)) < 0.01 and grey(low) < grey(paired)  # "as without it"
  assert held(low) >= low["test"]["random"]["landed_on_platform"]  # "no more than random ones"
  assert (f"through a fixed Gaussian blur of {contrast.LOWPASS_SIGMA:g} px (`--input-norm lowpass`, 25,000 samples) "
          f"the twins recipe lands {pct(low, 'heldout')} under held-out looks, as without it, and "
          f"{pct(low, 'default')} in the grey room ({share(low['test']):.2f}x; {100 * val(low):.1f}% of the "
          f"validation rooms; from another DAgger seed {pct(low_again, 'heldout')} and {pct(low_again, 'default')}, "
          f"against {pct(again, 'heldout')} and {pct(again, 'default')} without the filter), though held-out looks "
          f"then cost it no more than random ones ({pct(low, 'random')})") in looks
  assert held(low_again) < held(again) and grey(low_again) < grey(again)
  assert f"Gaussian blur (sigma {contrast.LOWPASS_SIGMA:g} px, which hides the finest scales" in readme
  assert f"gain to a mean of {contrast.EXPOSURE_MEAN:g} grey levels, so a dim room" in readme
  plain_name = "recurrent-tuned-teacher-dagger-twins-random-augment"
  lit_name = "recurrent-tuned-teacher-dagger-twins-exposure-random-augment"
  lit, lit_again, plain = rows[lit_name], rows[lit_name + "+seed1"], rows[plain_name]
  import brightness_study
  import study_common
  dim = study_common.load(brightness_study.MEASUREMENTS, brightness_study.VERSION, None, "run the study")["rows"]
  quarter = lambda row, q: f"{100 * dim[row + '/heldout']['quarters'][q]['landed_on_platform']:.1f}%"  # noqa: E731
  assert (f"under held-out looks it lands {quarter(plain_name, 0)} of the darkest quarter of the validation rooms "
          f"and {quarter(plain_name, -1)} of the brightest") in looks
  assert (f"the twins recipe lands {pct(lit, 'heldout')} under held-out looks, {pct(lit, 'random')} under random "
          f"ones and {pct(lit, 'default')} in the grey room ({share(lit['test']):.2f}x; without it "
          f"{pct(plain, 'heldout')}, {pct(plain, 'random')} and {pct(plain, 'default')}), and {100 * val(lit):.1f}% of "
          f"the validation rooms, the most of any pilot trained on random looks; from another DAgger seed "
          f"{pct(lit_again, 'heldout')}, {pct(lit_again, 'random')} and {pct(lit_again, 'default')} "
          f"({100 * val(lit_again):.1f}% of the validation rooms)") in looks
  assert val(lit) == max(val(r) for k, r in rows.items() if appearance_study.trained_on_random_looks(k))
  again = rows["recurrent-tuned-teacher-dagger-twins-random-augment+seed1"]
  gain = lambda runs, look, sign=1: " and ".join(  # noqa: E731  (each run's points over its baseline)
      f"{sign * 100 * (r['test'][look]['landed_on_platform'] - b['test'][look]['landed_on_platform']):.1f}"
      for r, b in runs)
  runs = ((lit, plain), (lit_again, again))  # (with the filter, without), seeds 0 and 1
  assert (f"random looks gain {gain(runs, 'random')} points in the two runs, held-out looks "
          f"{gain(runs, 'heldout')}.") in looks
  lit_more = rows[lit_name + "@50000"]
  assert val(lit_more) < val(lit)  # "but only"
  assert (f"On 50,000 samples it lands {pct(lit_more, 'heldout')} under held-out looks, {pct(lit_more, 'random')} "
          f"under random ones and {pct(lit_more, 'default')} in the grey room ({share(lit_more['test']):.2f}x), but "
          f"only {100 * val(lit_more):.1f}% of the validation rooms.") in looks
  assert f"nothing ({quarter(lit_name, 0)} of the darkest quarter under held-out looks)" in looks
  from tello_mj.sim import appearance
  blurred = lambda row, b, k="landed_on_platform": f"{100 * dim[row + '/heldout']['blur'][b][k]:.1f}%"  # noqa: E731
  assert brightness_study.BLUR_BINS[-1][0] == appearance.MAX_BLUR["random"]  # "blurred by more than 0.8 px"
  assert (f"held-out looks blur half their rooms by up to {appearance.MAX_BLUR['heldout']:g} px where random ones "
          f"stop at {appearance.MAX_BLUR['random']:g} px, and of the validation rooms blurred by more than "
          f"{appearance.MAX_BLUR['random']:g} px it lands {blurred(lit_name, -1)} (the twins model "
          f"{blurred(plain_name, -1)}), against {blurred(lit_name, 0)} of the sharp ones; "
          f"{blurred(lit_name, -1, 'did_not_land')} of those flights never land.") in looks
  sharpened = rows[lit_name + "-blur"]
  assert val(sharpened) < val(lit) and grey(sharpened) < grey(lit)  # "it costs the grey room"
  assert (f"(`--augment-blur {appearance_study.BLUR:g}` with the filter, 25,000 samples) buys little of that back: "
          f"{blurred(lit_name + '-blur', -1)} of those rooms, {pct(sharpened, 'heldout')} under held-out looks in all, "
          f"and it costs the grey room, {pct(sharpened, 'default')} ({share(sharpened['test']):.2f}x; "
          f"{100 * val(sharpened):.1f}% of the validation rooms).") in looks
  looks_only = rows[lit_name + "-blur-looks"]
  assert grey(sharpened) < grey(looks_only) < grey(lit) and val(looks_only) < val(lit)  # "keeps more", "yet"
  import look_parts_study
  parts = study_common.load(look_parts_study.MEASUREMENTS, look_parts_study.VERSION, None, "run the study")["rows"]
  unblurred = lambda name: 100 * (parts[name]["without"]["blur"]["landed_on_platform"]  # noqa: E731
                                  - rows[name]["test"]["heldout"]["landed_on_platform"])
  assert (f"(`--augment-blur-on looks`, the grey twins sharp) keeps more of the grey room, "
          f"{pct(looks_only, 'default')}, and lands {blurred(lit_name + '-blur-looks', -1)} of those rooms, yet "
          f"{pct(looks_only, 'heldout')} under held-out looks in all and {pct(looks_only, 'random')} under random ones "
          f"({share(looks_only['test']):.2f}x; {100 * val(looks_only):.1f}% of the validation rooms); taking the "
          f"held-out looks' blur away still gains it {unblurred(lit_name + '-blur-looks'):.1f} points (the shipped "
          f"model {unblurred(lit_name):.1f}).") in looks
  looks_again = rows[lit_name + "-blur-looks+seed1"]
  runs = ((looks_only, lit), (looks_again, lit_again))  # (blurring the looks, not), seeds 0 and 1
  assert all(held(r) > held(b) and grey(r) < grey(b) for r, b in runs)  # "gain", "loses"
  assert (f"From another DAgger seed it lands {pct(looks_again, 'heldout')}, {pct(looks_again, 'random')} and "
          f"{pct(looks_again, 'default')} ({share(looks_again['test']):.2f}x; {100 * val(looks_again):.1f}% of the "
          f"validation rooms) against the unblurred recipe's {pct(lit_again, 'heldout')}, {pct(lit_again, 'random')} "
          f"and {pct(lit_again, 'default')} from that seed: held-out looks gain {gain(runs, 'heldout')} points in the "
          f"two runs, the grey room loses {gain(runs, 'default', -1)}.") in looks
  wider = rows[lit_name.replace("-tuned-", "-tuned-widened-")]
  assert appearance_study.WIDENED == (8, 16, 32, 32) and val(wider) < val(lit)
  assert pct(wider, 'heldout') == pct(lit, 'heldout')  # "as without"
  assert (f"the recipe lands {pct(wider, 'heldout')} under held-out looks, as without, {pct(wider, 'random')} under "
          f"random ones and {pct(wider, 'default')} in the grey room ({share(wider['test']):.2f}x), and "
          f"{100 * val(wider):.1f}% of the validation rooms against {100 * val(lit):.1f}%") in looks
  tied = rows["recurrent-tuned-teacher-bc-twins-consistency-random-augment@50000"]
  assert val(tied) < val(twins) and all(tied["test"][k]["landed_on_platform"] < twins["test"][k]["landed_on_platform"]
                                        for k in twins["test"])  # "worse on every count"
  assert tied["test"]["heldout"]["crashed"] > twins["test"]["heldout"]["crashed"]
  assert (f"does worse on every count: {100 * val(tied):.1f}% of the validation rooms, {pct(tied, 'heldout')} and "
          f"{pct(tied, 'default')} ({share(tied['test']):.2f}x), crashing {pct(tied, 'heldout', 'crashed')} under "
          "held-out looks") in looks
  augmented, plain = landed["bc-default-augment"], landed["bc-default"]
  assert (f"lands {augmented['heldout']} under held-out looks against {plain['heldout']} without it, and "
          f"{augmented['default']} in the grey room against {plain['default']}") in readme


def test_the_brightness_section_agrees_with_its_measurement_file():
  sys.path.insert(0, str(ROOT / "studies"))
  import brightness_study
  import study_common

  study = study_common.load(brightness_study.MEASUREMENTS, brightness_study.VERSION, None, "run the study")
  begin, end = docs.markers("brightness")
  text = docs.RESULTS.read_text()
  assert text[text.index(begin):text.index(end) + len(end)] == brightness_study.section(study)
  for row in study["rows"].values():  # each quarter's rooms add up to the row's landings
    quarters = row["quarters"]
    assert sum(q["rooms"] for q in quarters) == row["flights"]
    assert abs(sum(q["rooms"] * q["landed_on_platform"] for q in quarters)
               - row["flights"] * row["landed_on_platform"]) < 0.01


def test_the_look_parts_section_and_the_looks_page_agree_with_its_measurement_files():
  sys.path.insert(0, str(ROOT / "studies"))
  import appearance_study
  import look_parts_study
  import study_common

  study = study_common.load(look_parts_study.MEASUREMENTS, look_parts_study.VERSION, None, "run the study")
  looks = appearance_study.load(appearance_study.MEASUREMENTS)
  begin, end = docs.markers("look-parts")
  text = docs.RESULTS.read_text()
  assert text[text.index(begin):text.index(end) + len(end)] == look_parts_study.section(study, looks)
  name = "recurrent-tuned-dagger-random-augment"
  pct = lambda o: f"{100 * o['landed_on_platform']:.1f}%"  # noqa: E731
  test = looks["rows"][name]["test"]
  page = docs.prose("docs/looks.md")
  without = study["rows"][name]["without"]
  assert (f"lands {pct(without['effects'])} under held-out looks without their camera effects "
          f"({pct(without['blur'])} without their blur alone, which held-out looks draw stronger than random ones) "
          f"against {pct(test['heldout'])} with them ({pct(test['default'])} in the grey room)") in page
  blurred = "recurrent-tuned-dagger-random-augment-blur"
  full = looks["rows"][blurred]["test"]["heldout"]["landed_on_platform"]
  gain = {part: 100 * (study["rows"][blurred]["without"][part]["landed_on_platform"] - full)
          for part in ("blur", "surfaces")}
  assert (f"it still lands {gain['blur']:.1f} points more under held-out looks without their blur and "
          f"{-gain['surfaces']:.1f} fewer without their textures") in page
  twins = "recurrent-tuned-teacher-dagger-twins-random-augment"
  without = study["rows"][twins]["without"]
  assert max(without, key=lambda part: without[part]["landed_on_platform"]) == "effects"  # "mostly"
  assert (f"it lands {pct(without['effects'])} of the held-out rooms without them and {pct(without['blur'])} "
          f"without their blur alone, against {pct(looks['rows'][twins]['test']['heldout'])} with them") in page
  doubled = study["rows"][f"{twins}@50000"]["without"]["blur"]
  assert (f"on 50,000 samples, {pct(doubled)} without their blur against "
          f"{pct(looks['rows'][twins + '@50000']['test']['heldout'])}") in page


def test_the_search_section_and_the_readme_agree_with_its_measurement_file():
  sys.path.insert(0, str(ROOT / "studies"))
  import search_study

  study = search_study.load(search_study.MEASUREMENTS)
  begin, end = docs.markers("search")
  text = docs.RESULTS.read_text()
  assert text[text.index(begin):text.index(end) + len(end)] == search_study.section(study)
  turns = study["rooms"]["turns"]
  assert len(turns) == 1000 and all(p["outcome"].count("unreachable") == 0 for p in study["pilots"].values())
  hidden = f"{100 * turns.count(None) / len(turns):.1f}%"
  readme = docs.prose("README.md")
  assert f"in {hidden} of the test rooms no heading from the start shows the platform" in readme
  landed = {}
  for pilot in ("tello-fisheye-thesis", "recurrent-64-dagger@100000"):
    for kind in (None, 0):
      flown = [o for o, t in zip(study["pilots"][pilot]["outcome"], turns) if t == kind]
      landed[pilot, kind] = f"{100 * flown.count('landed_on_platform') / len(flown):.1f}%"
  thesis = "tello-fisheye-thesis"
  assert (f"default (`{thesis}`) lands in {landed[thesis, None]} of its flights and the recurrent pilot by DAgger "
          f"on 100,000 samples in {landed['recurrent-64-dagger@100000', None]}, against {landed[thesis, 0]} and "
          f"{landed['recurrent-64-dagger@100000', 0]} where the platform is in view at takeoff") in readme

  def share(pilot: str, hidden_only: bool) -> str:
    out = [o for o, t in zip(study["pilots"][pilot]["outcome"], turns) if t is None or not hidden_only]
    return f"{100 * out.count('landed_on_platform') / len(out):.1f}%"

  assert (f"(`dagger --oracle searching`, which knows only what its camera has shown) lands in "
          f"{share('searching-oracle', False)} of the test rooms and {share('searching-oracle', True)} of the hidden "
          f"ones; the recurrent pilot it teaches by DAgger on 25,000 samples (the shipped model) lands in "
          f"{share('recurrent-64-search-dagger@25000', True)} of the hidden rooms") in readme
  # that memory study row is the model shipped:
  shipped = json.loads((ROOT / "tello_mj" / "models" / "tello-fisheye" / "metrics.json").read_text())
  row = json.loads(search_study.MEMORY.read_text())["rows"][search_study.SHIPPED_ROW]
  assert row["test_metrics"] == {k: shipped[k] for k in row["test_metrics"]}


def test_a_model_card_names_a_wider_encoder_and_an_input_normalisation():
  import ship_model

  card = json.loads((ROOT / "tello_mj" / "models" / "tello-fisheye" / "model.json").read_text())
  assert ship_model._network(card) == ("The recurrent pilot (the thesis encoder into a GRU of 64 units; "
                                       "124,493 parameters)")
  card["architecture"]["filters"], card["parameters"] = [16, 32, 32, 32], 188101
  assert ship_model._network(card) == ("The recurrent pilot (the thesis encoder with filters 16, 32, 32, 32 "
                                       "into a GRU of 64 units; 188,101 parameters)")
  card["architecture"]["input_norm"] = "local"
  assert ship_model._network(card) == ("The recurrent pilot (the thesis encoder with filters 16, 32, 32, 32 "
                                       "into a GRU of 64 units, its frames through local contrast normalisation; "
                                       "188,101 parameters)")
  card["architecture"]["input_norm"] = "lowpass"
  assert "GRU of 64 units, its frames through a fixed Gaussian low-pass; 188,101" in ship_model._network(card)
  card["architecture"]["input_norm"] = "exposure"
  assert "GRU of 64 units, its frames through a fixed auto-exposure; 188,101" in ship_model._network(card)
  assert ship_model._network({"architecture": {"filters": [4, 4, 4, 4]}, "parameters": 10}) == (
      "The thesis network with encoder filters 4, 4, 4, 4 (10 parameters)")


def test_the_randomised_model_ships_beside_the_default_as_its_validation_rooms_chose():
  """tello_mj/models/tello-fisheye-random: of the appearance study's pilots trained on random looks
  (or half of them), the one that lands most on the validation rooms, too far short of the default
  model there to replace it; its card's table under every look is that row's, and its own
  evaluation (the card's closed loop) is the row's grey-room one."""
  import re

  sys.path.insert(0, str(ROOT / "studies"))
  import appearance_study
  import ship_model

  folder = ROOT / "tello_mj" / "models" / "tello-fisheye-random"
  card, text = json.loads((folder / "model.json").read_text()), (folder / "README.md").read_text()
  assert card["appearance"] == "random" and card["kind"] == "recurrent"
  row = re.search(r"The appearance study's row `([^`]+)`", text).group(1)
  assert "## Under every look\n" + text.split("## Under every look\n")[1].split("## Where it fails")[0] == (
      "\n".join(ship_model._looks(row)) + "\n")
  rows = appearance_study.load(appearance_study.MEASUREMENTS)["rows"]
  val = lambda k: rows[k]["validation"]["landed_on_platform"]  # noqa: E731
  assert max(filter(appearance_study.trained_on_random_looks, rows), key=val) == row
  assert val(row) < val("tello-fisheye") - 0.01  # not within a point: beside the default, not as it
  flown = rows[row]["test"]["default"]
  assert (f"| {100 * flown['landed_on_platform']:.1f}% | {100 * flown['crashed']:.1f}% | "
          f"{100 * flown['landed_outside']:.1f}% | {100 * flown['did_not_land']:.1f}% |") in text.split(
              "## Closed loop")[1].split("##")[0]
  readme = docs.prose("README.md")
  landed = {look: f"{100 * rows[row]['test'][look]['landed_on_platform']:.1f}%" for look in ("default", "heldout")}
  assert (f"the teacher's DAgger with twins, its frames through a fixed auto-exposure: {landed['default']} landed "
          f"in the grey room, {landed['heldout']} under held-out looks, on the same test flights") in readme
  assert card["architecture"]["input_norm"] == "exposure" and "-exposure-" in row


def test_the_readme_quotes_the_shipped_models_cards():
  """README's "How well it flies": the default model's and the thesis network's closed-loop figures
  and the default model's short rooms, as their cards (written by tools/ship_model.py) give them."""
  readme = docs.prose("README.md")
  landed, crashed, outside, not_landed = results_summary.card_outcomes("tello-fisheye")
  assert (f"On 1,000 test flights it lands on the platform in {landed} and crashes in {crashed} (the thesis: "
          f"85.2% and 14.1% at 100k samples, 87.8% and 1.6% at 1M); {outside} land outside and {not_landed} do "
          "not land.") in readme
  card = (ROOT / "tello_mj" / "models" / "tello-fisheye" / "README.md").read_text()
  short = next(line for line in card.split("## Where it fails")[1].splitlines() if line.startswith("| <= 20 |"))
  flights, landed = [c.strip() for c in short.split("|")[2:4]]
  assert f"and in {landed} of the {flights} rooms whose optimal path is at most 20 commands long" in readme
  landed, crashed = results_summary.card_outcomes("tello-fisheye-thesis")[:2]
  assert f"{landed} landed and {crashed} crashed on the same test flights" in readme


def test_the_sampling_section_is_written_from_its_measurement_file():
  sys.path.insert(0, str(ROOT / "studies"))
  import sampling_study

  study = sampling_study.study_common.load(sampling_study.MEASUREMENTS, sampling_study.VERSION, None, "rerun it")
  thesis = dict(study["rows"]["tello-fisheye-thesis test default"]["temperatures"])
  assert thesis[0]["landed_on_platform"] == 0.895  # the thesis network's argmax, as its appearance row
  begin, end = docs.markers("sampling")
  text = docs.RESULTS.read_text()
  assert text[text.index(begin):text.index(end) + len(end)] == sampling_study.section(study)


def test_the_sampling_prose_quotes_its_measurement_file():
  sys.path.insert(0, str(ROOT / "studies"))
  import sampling_study

  study = sampling_study.study_common.load(sampling_study.MEASUREMENTS, sampling_study.VERSION, None, "rerun it")
  thesis = dict(study["rows"]["tello-fisheye-thesis test default"]["temperatures"])
  row = study["rows"]["tello-fisheye-random validation heldout"]
  held = dict(row["temperatures"])
  pct = lambda t, outcome: f"{100 * t[outcome]:.1f}%"  # noqa: E731
  results, decisions = docs.prose("docs/results.md"), docs.prose("docs/decisions.md")
  t0, t25, t5, t1 = thesis[0], thesis[0.25], thesis[0.5], held[1]
  assert (f"flights that do not land fall from {pct(t0, 'did_not_land')} to {pct(t5, 'did_not_land')} at "
          f"temperature 0.5") in results
  assert (f"landings outside ({pct(t0, 'landed_outside')} to {pct(t5, 'landed_outside')}) and crashes "
          f"({pct(t0, 'crashed')} to {pct(t5, 'crashed')})") in results
  assert f"than the argmax ({pct(t0, 'landed_on_platform')}; {pct(t25, 'landed_on_platform')} at 0.25)" in results
  assert (f"never lands at all in {pct(held[0], 'did_not_land')} of {row['flights']} validation flights, sampling "
          f"trades the same way: {pct(held[0], 'landed_on_platform')} land on the platform at the argmax, "
          f"{pct(held[0.5], 'landed_on_platform')} at 0.5 (within the noise of {row['flights']} flights, with "
          f"crashes up from {pct(held[0], 'crashed')} to {pct(held[0.5], 'crashed')}) and "
          f"{pct(t1, 'landed_on_platform')} at 1") in results
  assert f"fall from {pct(t0, 'did_not_land')} to {pct(t5, 'did_not_land')} at T = 0.5" in decisions
  assert (f"({pct(t0, 'landed_on_platform')} -> {pct(t5, 'landed_on_platform')}; T = 0.25: "
          f"{pct(t25, 'landed_on_platform')})") in decisions
  assert (f"{row['flights']} validation flights) T = 0.5 lands {pct(held[0.5], 'landed_on_platform')} against "
          f"{pct(held[0], 'landed_on_platform')} for the argmax, inside the noise, with more crashes "
          f"({pct(held[0.5], 'crashed')} against {pct(held[0], 'crashed')})") in decisions
