"""The docs' generated sections are what their studies write from the measurement files, and the
shipped models' cards agree with the study rows they came from."""

import json
import pathlib
import re

import pytest

from research import (
  appearance_study,
  brightness_study,
  docs,
  landing_view_study,
  look_parts_study,
  memory_study,
  results_summary,
  sampling_study,
  search_study,
  ship_model,
  study_common,
)

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _measured(module) -> dict:
  return study_common.load(module.MEASUREMENTS, module.VERSION, None, "run the study")


SECTIONS = {  # section name: what its study writes there now
  "memory": lambda: memory_study.section(study := memory_study.load(memory_study.MEASUREMENTS),
                                         memory_study.picture_text(study)),
  "landing-view": lambda: landing_view_study.section(landing_view_study.load(landing_view_study.MEASUREMENTS)),
  "appearance": lambda: appearance_study.section(appearance_study.load(appearance_study.MEASUREMENTS)),
  "brightness": lambda: brightness_study.section(_measured(brightness_study)),
  "look-parts": lambda: look_parts_study.section(_measured(look_parts_study),
                                                 appearance_study.load(appearance_study.MEASUREMENTS)),
  "search": lambda: search_study.section(search_study.load(search_study.MEASUREMENTS)),
  "sampling": lambda: sampling_study.section(_measured(sampling_study)),
}


@pytest.mark.parametrize("name", sorted(SECTIONS))
def test_a_generated_section_is_what_its_study_writes_from_its_measurement_file(name):
  begin, end = docs.markers(name)
  text = docs.RESULTS.read_text()
  assert text[text.index(begin):text.index(end) + len(end)] == SECTIONS[name]()


def test_the_results_summary_is_generated_from_the_tables_below_it():
  text = docs.RESULTS.read_text()
  assert text.index("<!-- summary:begin -->") < text.index("<!-- shipped:begin -->")
  current = results_summary.section(text, "summary") + docs.markers("summary")[1]
  assert current == results_summary.summary(text)
  landed, crashed = results_summary.card_outcomes("tello-fisheye")[:2]
  assert f"| **{landed}** | **{crashed}** |" in current  # the shipped model's row, as its card


def test_a_measurement_file_of_another_version_is_refused_with_what_to_do(tmp_path):
  (tmp_path / "old.json").write_text('{"version": 0, "rows": {}}')
  with pytest.raises(SystemExit, match="version 0.*measure its rows again"):
    memory_study.load(tmp_path / "old.json")


def test_the_memory_studys_shipped_row_is_the_shipped_model():
  shipped = json.loads((ROOT / "tello_mj" / "models" / "tello-fisheye" / "metrics.json").read_text())
  row = json.loads(search_study.MEMORY.read_text())["rows"][search_study.SHIPPED_ROW]
  assert row["test_metrics"] == {k: shipped[k] for k in row["test_metrics"]}


def test_a_model_card_names_a_wider_encoder_and_an_input_normalisation():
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
  card["architecture"]["input_norm"] = "exposure"
  assert "GRU of 64 units, its frames through a fixed auto-exposure; 188,101" in ship_model._network(card)
  assert ship_model._network({"architecture": {"filters": [4, 4, 4, 4]}, "parameters": 10}) == (
      "The thesis network with encoder filters 4, 4, 4, 4 (10 parameters)")


def test_the_randomised_model_ships_beside_the_default_as_its_validation_rooms_chose():
  """tello_mj/models/tello-fisheye-random: of the appearance study's pilots trained on random looks
  (or half of them), the one that lands most on the validation rooms, too far short of the default
  model there to replace it; its card's table under every look is that row's, and its own
  evaluation (the card's closed loop) is the row's grey-room one."""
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
  assert card["architecture"]["input_norm"] == "exposure"
