"""A DAgger run's curve and how its last model fails, on the default-seed test flights.

    python -m research.dagger_curve --run runs/dagger-50k --flights 1000 --workers 2

Reads the run's dagger.json (every round's 200-flight evaluation), flies the last round's model
(or --round R) on --flights test flights, sorts its failures by what the flight did last, and writes
a section `dagger-curve-<samples>k` into docs/research/results.md. Nothing in the section is typed by hand.
"""

import argparse
import datetime
import json
import os
import pathlib
import platform
import statistics

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

from research import docs  # noqa: E402
from tello_mj import actions  # noqa: E402
from tello_mj.pipeline import evaluate, report  # noqa: E402
from train_jax.policy import ModelPolicy  # noqa: E402

SPIN = 16  # a flight that ends with this many turns in a row is "turning in place"


def failures(records: list[dict]) -> dict:
  """Counts by outcome of what went wrong: the rooms of crashes, the tail of flights that did not
  land (the same turn SPIN times in a row or not), the distance of landings outside."""
  crashed = [r for r in records if r["outcome"] == "crashed"]
  stuck = [r for r in records if r["outcome"] == "did_not_land"]
  outside = [r for r in records if r["outcome"] == "landed_outside"]
  turns = {actions.CW, actions.CCW}
  spinning = [r for r in stuck if len(r["actions"]) >= SPIN and len(set(r["actions"][-SPIN:])) == 1
              and r["actions"][-1] in turns]
  return {
      "crashed": len(crashed),
      "crashed_obstacles_mean": statistics.fmean(r["n_obstacles"] for r in crashed) if crashed else None,
      "did_not_land": len(stuck),
      "spinning": len(spinning),
      "spinning_distance_median": statistics.median(r["end_distance"] for r in spinning) if spinning else None,
      "landed_outside": len(outside),
      "outside_distance_median": statistics.median(r["end_distance"] for r in outside) if outside else None,
      "flights": len(records),
      "mean_obstacles": statistics.fmean(r["n_obstacles"] for r in records),
  }


LENGTHS = ((0, 20), (21, 30), (31, 40), (41, 100))  # optimal (BFS) path length buckets, commands


def by_length(records: list[dict]) -> list[dict]:
  """Outcome shares by the optimal path length of the flight's room (long paths: detours)."""
  rows = []
  for lo, hi in LENGTHS:
    group = [r for r in records if lo <= r["bfs_length"] <= hi]
    share = {o: sum(r["outcome"] == o for r in group) / len(group) if group else None
             for o in report.OUTCOMES}
    rows.append({"lengths": (lo, hi), "flights": len(group), **share})
  return rows


def _pct(n: int, total: int) -> str:
  return f"{100 * n / total:.1f}%"


def _metres(value: float | None) -> str:
  return "-" if value is None else f"{value:.2f} m"


def _number(value: float | None) -> str:
  return "-" if value is None else f"{value:.1f}"


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--run", type=pathlib.Path, required=True, help="a `tello-mj dagger` --out")
  parser.add_argument("--round", type=int, default=None, help="round to fly (default the last)")
  parser.add_argument("--flights", type=int, default=1000)
  parser.add_argument("--workers", type=int, default=2)
  args = parser.parse_args()
  state = json.loads((args.run / "dagger.json").read_text())
  rounds = state["rounds"]
  chosen = rounds[-1] if args.round is None else next(r for r in rounds if r["round"] == args.round)
  model_dir = args.run / f"round_{chosen['round']}"
  camera = state["config"]["camera"]["preset"]
  records = evaluate.run(evaluate.EvalConfig(flights=args.flights),
                         ModelPolicy(model_dir, camera), workers=args.workers)
  summary = report.summarize(records, {})
  why, lengths = failures(records), by_length(records)
  (args.run / f"curve_round_{chosen['round']}.json").write_text(
      json.dumps({"summary": summary, "failures": why, "by_length": lengths}, indent=2) + "\n")
  cfg = state["config"]
  training = cfg.get("train", cfg)  # (a run before 0.1.0: its training fields beside the others)
  name = f"dagger-curve-{round(chosen['samples'] / 1000)}k"
  begin, end = docs.markers(name)
  o, n, empty = summary["outcomes"], args.flights, summary["by_obstacles"][0]
  chosen_option = "" if args.round is None else f" --round {args.round}"
  lines = [begin, f"## DAgger to {chosen['samples']:,} samples: its rounds and failures", "",
           f"{datetime.date.today()}, `tello-mj dagger --rounds {len(rounds)} --first-round-samples "
           f"{cfg['first_round_samples']} --samples-per-round {cfg['samples_per_round']} --epochs "
           f"{training['epochs']} --patience {training['patience']} --workers 2 --out {args.run}`, then "
           f"`python -m research.dagger_curve --run {args.run}{chosen_option} --flights {n}` on "
           f"{platform.machine()}, "
           f"{os.cpu_count()} cores (CPU only).", "",
           "| round | oracle share | samples | landed (200 flights) | crashed (200) | test set accuracy "
           "| test macro-F1 |",
           "|---:|---:|---:|---:|---:|---:|---:|"]
  for r in rounds:
    lines.append(f"| {r['round']} | {r['beta']:.3f} | {r['samples']:,} | "
                 f"{100 * r['outcomes']['landed_on_platform']:.1f}% | {100 * r['outcomes']['crashed']:.1f}% | "
                 f"{100 * r['test_set_accuracy']:.1f}% | {100 * r['test_macro_f1']:.1f}% |")
  lines += ["", f"Round {chosen['round']} on {n:,} test flights, seed 0: landed on platform "
            f"{100 * o['landed_on_platform']:.1f}%, crashed {100 * o['crashed']:.1f}%, landed outside "
            f"{100 * o['landed_outside']:.1f}%, did not land {100 * o['did_not_land']:.1f}%; rooms without "
            f"obstacles {100 * empty['landed_on_platform']:.1f}% of {empty['flights']}.", "",
            "How its flights fail:", "",
            "| failure | flights | share of all | detail |", "|---|---:|---:|---|"]
  lines.append(f"| crashed | {why['crashed']} | {_pct(why['crashed'], n)} | "
               f"{_number(why['crashed_obstacles_mean'])} obstacles in the room on average (all flights: "
               f"{why['mean_obstacles']:.1f}) |")
  lines.append(f"| did not land, turning in place | {why['spinning']} | {_pct(why['spinning'], n)} | the "
               f"last {SPIN} commands the same turn; median {_metres(why['spinning_distance_median'])} "
               f"from the platform |")
  lines.append(f"| did not land, other | {why['did_not_land'] - why['spinning']} | "
               f"{_pct(why['did_not_land'] - why['spinning'], n)} | |")
  lines.append(f"| landed outside | {why['landed_outside']} | {_pct(why['landed_outside'], n)} | median "
               f"{_metres(why['outside_distance_median'])} from the platform's centre |")
  lines += ["", "By the length of the room's optimal path (commands from the start):", "",
            "| optimal path | flights | landed on platform | crashed | landed outside | did not land |",
            "|---|---:|---:|---:|---:|---:|"]
  for row in lengths:
    lo, hi = row["lengths"]
    cells = " | ".join("-" if row[o] is None else f"{100 * row[o]:.1f}%" for o in
                       ("landed_on_platform", "crashed", "landed_outside", "did_not_land"))
    lines.append(f"| {lo}-{hi} | {row['flights']} | {cells} |")
  lines.append(end)
  section = "\n".join(lines)
  print(section)
  docs.write_section(name, section, docs.RESULTS)


if __name__ == "__main__":
  main()
