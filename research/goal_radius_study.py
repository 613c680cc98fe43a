"""Which goal radius should the oracle land within? The thesis network trained on labels made with
each radius (same sample budget, same collection and training seeds), flown on validation rooms to
choose and on the test rooms to report.

    python -m research.goal_radius_study --samples 25000 --epochs 8 --workers 2

For each radius r: `collect --samples N --goal-radius r` (collection seed 0), `train --target label`
(seed 0, the best epoch by validation macro-F1), then `eval` on --val-flights validation rooms and
--flights test rooms (seed 0). The choice is the radius with the most validation landings on the
platform (fewest crashes on a tie); the test flights only report. Rows of earlier runs stay
(out/study.json); a rerun reuses finished collections and trainings. Writes section `goal-radius`
of docs/research/results.md; runs go to --out.
"""

import argparse
import datetime
import json
import os
import pathlib
import platform

import h5py

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

from research import docs  # noqa: E402
from tello_mj.pipeline import collect, evaluate, report  # noqa: E402
from train_jax import train  # noqa: E402
from train_jax.policy import ModelPolicy  # noqa: E402


def _eval(model_dir: pathlib.Path, flights: int, split: str, workers: int) -> dict:
  records = evaluate.run(evaluate.EvalConfig(flights=flights, split=split), ModelPolicy(model_dir, "fisheye"),
                         workers=workers)
  return report.summarize(records, {})


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--samples", type=int, default=25_000)
  parser.add_argument("--epochs", type=int, default=8)
  parser.add_argument("--radii", default="0.10,0.15,0.20", help="comma-separated goal radii (m)")
  parser.add_argument("--val-flights", type=int, default=500)
  parser.add_argument("--flights", type=int, default=1000)
  parser.add_argument("--workers", type=int, default=2)
  parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/goal-radius"))
  parser.add_argument("--no-write", action="store_true", help="do not write docs/research/results.md")
  parser.add_argument("--write-only", action="store_true", help="write docs/research/results.md from out/study.json")
  args = parser.parse_args()
  args.out.mkdir(parents=True, exist_ok=True)
  study = args.out / "study.json"
  rows = json.loads(study.read_text())["rows"] if study.exists() else {}
  for text in [] if args.write_only else args.radii.split(","):
    radius = float(text)
    name = f"{radius:.2f}"
    out = args.out / f"r{name}"
    out.mkdir(parents=True, exist_ok=True)
    data = out / "data.h5"
    collect.run(collect.CollectConfig(samples=args.samples, goal_radius=radius), data, workers=args.workers)
    with h5py.File(data, "r") as f:
      lengths = f["flights"]["bfs_length"][:]
    model = out / "model"
    if (model / "metrics.json").exists():  # trained by an earlier run of the study: reused
      test_metrics = json.loads((model / "metrics.json").read_text())
    else:
      test_metrics = train.fit(train.TrainConfig(epochs=args.epochs, patience=args.epochs, target="label"),
                               data, model)["test"]
    history = json.loads((model / "history.json").read_text())
    rows[name] = {"radius": radius, "samples": args.samples, "mean_path": float(lengths.mean()),
                  "test_metrics": {k: test_metrics[k] for k in ("accuracy", "macro_f1", "set_accuracy")},
                  "train_seconds": sum(h["seconds"] for h in history),
                  "validation": _eval(model, args.val_flights, "validation", args.workers)["outcomes"],
                  "test": _eval(model, args.flights, "test", args.workers)["outcomes"], "command": command(args)}
    study.write_text(json.dumps({"rows": rows}, indent=1))
    print(name, json.dumps(rows[name]["validation"]), json.dumps(rows[name]["test"]), flush=True)
  if not args.no_write:
    write(args, rows)


def command(args) -> str:
  return (f"python -m research.goal_radius_study --samples {args.samples} --epochs {args.epochs} --radii "
          f"{args.radii} --val-flights {args.val_flights} --flights {args.flights} --workers {args.workers}")


def chosen(rows: dict) -> str:
  """The radius with the most validation landings on the platform, then the fewest crashes."""
  return max(rows, key=lambda k: (rows[k]["validation"]["landed_on_platform"], -rows[k]["validation"]["crashed"]))


def write(args, rows: dict) -> None:
  begin, end = docs.markers("goal-radius")
  pick = chosen(rows)
  n_val = args.val_flights
  commands = sorted({r["command"] for r in rows.values()})
  lines = [begin, "## The oracle's goal radius", "",
           f"{datetime.date.today()}, {', '.join(f'`{c}`' for c in commands)} on {platform.machine()}, "
           f"{os.cpu_count()} cores (CPU "
           f"only). Per radius: {args.samples:,} samples (collection seed 0), the thesis network trained "
           f"{args.epochs} epochs on the labels (best epoch by validation macro-F1), flown on {n_val} "
           f"validation rooms (for the choice) and {args.flights} test rooms (seed 0, reported).", "",
           "| goal radius | mean optimal path (commands) | validation: landed / crashed | test: landed on "
           "platform | crashed | landed outside | did not land | test macro-F1 | training hours |",
           "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
  for name in sorted(rows):
    row = rows[name]
    v, o = row["validation"], row["test"]
    mark = " (chosen)" if name == pick else ""
    lines.append(f"| {name} m{mark} | {row['mean_path']:.2f} | {100 * v['landed_on_platform']:.1f}% / "
                 f"{100 * v['crashed']:.1f}% | {100 * o['landed_on_platform']:.1f}% | {100 * o['crashed']:.1f}% | "
                 f"{100 * o['landed_outside']:.1f}% | {100 * o['did_not_land']:.1f}% | "
                 f"{100 * row['test_metrics']['macro_f1']:.1f}% | {row['train_seconds'] / 3600:.2f} |")
  lines += ["", f"Chosen on the validation rooms: {pick} m.", end]
  docs.write_section("goal-radius", "\n".join(lines), docs.RESULTS)


if __name__ == "__main__":
  main()
