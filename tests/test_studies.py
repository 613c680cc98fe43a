"""The study scripts' summaries of flight records (the numbers their tables print)."""

import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "studies"))
sys.path.insert(0, str(ROOT / "tools"))

import memory_study  # noqa: E402

from tello_mj import actions  # noqa: E402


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


def test_shipping_is_chosen_by_validation_rooms_only():
  def row(method, landed, crashed, test_landed):
    return {"method": method, "samples": 50_000, "validation": {"landed_on_platform": landed, "crashed": crashed},
            "test": {"landed_on_platform": test_landed}}
  rows = {"shipped@29166": row("shipped", 0.896, 0.03, 0.895), "a@50000": row("recurrent-64", 0.90, 0.05, 0.80),
          "b@50000": row("thesis", 0.90, 0.02, 0.70), "c@50000": row("history-8", 0.85, 0.0, 0.99)}
  text = memory_study.shipping(rows)
  assert "thesis at 50,000 samples (90.0% / 2.0%) lands more often" in text  # a tie on landings: fewer crashes
  rows["shipped@29166"]["validation"]["landed_on_platform"] = 0.95
  assert "stays the default; the nearest is thesis at 50,000 samples" in memory_study.shipping(rows)
