"""Behaviour cloning vs optimal-set labels vs DAgger at one total sample budget, on the same 1000
default-seed test flights.

    python -m research.dagger_study --samples 25000 --rounds 4 --epochs 8 --workers 2

- BC: `collect --samples N`, `train --target label`.
- Set: the same file, `train --target set`.
- DAgger: `dagger --rounds R`: round 0 collects N/2, each later round N/(2(R-1)), target set; or,
  with --dagger-run, the last round of an existing `tello-mj dagger` run.
--methods runs some of them; the rows of earlier runs of the study stay (out/N k/study.json).
Writes its section into docs/research/results.md between `dagger-<N>` markers; runs go to --out.
"""

import argparse
import datetime
import json
import os
import pathlib
import platform
import time

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

from research import docs  # noqa: E402
from tello_mj.pipeline import collect, dagger, evaluate, report  # noqa: E402
from train_jax import train  # noqa: E402
from train_jax.policy import ModelPolicy  # noqa: E402

THESIS = {"100k": (85.2, 14.1), "500k": (92.9, 6.1), "1M": (87.8, 1.6)}


def _eval(model_dir: pathlib.Path, flights: int, workers: int) -> dict:
  config = evaluate.EvalConfig(flights=flights)
  records = evaluate.run(config, ModelPolicy(model_dir, "fisheye"), workers=workers)
  return report.summarize(records, {})


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--samples", type=int, default=25_000)
  parser.add_argument("--rounds", type=int, default=4)
  parser.add_argument("--epochs", type=int, default=8)
  parser.add_argument("--flights", type=int, default=1000)
  parser.add_argument("--workers", type=int, default=2)
  parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/dagger-study"))
  parser.add_argument("--methods", default="label,set,dagger", help="comma-separated subset")
  parser.add_argument("--dagger-run", type=pathlib.Path, default=None,
                      help="take DAgger's row from this `tello-mj dagger` run instead of running one")
  args = parser.parse_args()
  methods = args.methods.split(",")
  if not set(methods) <= {"label", "set", "dagger"}:
    parser.error(f"--methods {args.methods}: choose from label, set, dagger")
  n, out = args.samples, args.out / f"{args.samples // 1000}k"
  out.mkdir(parents=True, exist_ok=True)
  study = out / "study.json"
  earlier = json.loads(study.read_text()) if study.exists() else {"rows": {}, "seconds": {}}
  rows, seconds = earlier["rows"], earlier["seconds"]
  t0 = time.perf_counter()
  data = out / "data.h5"
  if {"label", "set"} & set(methods):
    collect.run(collect.CollectConfig(samples=n), data, workers=args.workers)
  for target in [m for m in ("label", "set") if m in methods]:
    t = time.perf_counter()
    fit = train.fit(train.TrainConfig(epochs=args.epochs, patience=args.epochs, target=target), data,
                    out / f"bc-{target}")
    rows[target] = {"test": fit["test"], "eval": _eval(out / f"bc-{target}", args.flights, args.workers),
                    "samples": n, "command": command(args)}
    seconds[target] = time.perf_counter() - t + (t - t0 if target == "label" else 0)
    print(target, json.dumps(rows[target]["eval"]["outcomes"]), flush=True)
  if "dagger" in methods:
    t = time.perf_counter()
    if args.dagger_run is None:
      per_round = n // 2 // max(args.rounds - 1, 1)
      # Round 0 gets half the budget: a first model good enough to visit useful states.
      config = dagger.DaggerConfig(rounds=args.rounds, samples_per_round=per_round,
                                   first_round_samples=n - per_round * (args.rounds - 1),
                                   train=dagger.training(epochs=args.epochs, patience=args.epochs))
      run_dir = out / "dagger"
      state = dagger.run(config, run_dir, train.dagger_learner(), workers=args.workers)
    else:
      run_dir = args.dagger_run
      state = json.loads((run_dir / "dagger.json").read_text())
    last = state["rounds"][-1]
    rows["dagger"] = {"test": {"accuracy": last["test_accuracy"], "macro_f1": last["test_macro_f1"],
                               "set_accuracy": last["test_set_accuracy"]},
                      "eval": _eval(run_dir / f"round_{last['round']}", args.flights, args.workers),
                      "samples": last["samples"], "rounds": state["rounds"], "run": str(run_dir),
                      "command": command(args)}
    if args.dagger_run is None:
      seconds["dagger"] = time.perf_counter() - t
    else:  # the run's own time, from its timing file
      timing = json.loads((run_dir / "dagger_timing.json").read_text())
      seconds["dagger"] = sum(r["data_s"] + r["train_s"] + r["eval_s"] for r in timing)
    print("dagger", json.dumps(rows["dagger"]["eval"]["outcomes"]), flush=True)
  study.write_text(json.dumps({"rows": rows, "seconds": seconds}, indent=2) + "\n")
  _write(args, rows, seconds)
  write_summary(args.out)


def command(args) -> str:
  """The study's command line as run (for the section's header)."""
  options = "".join([f" --methods {args.methods}" if args.methods != "label,set,dagger" else "",
                     f" --dagger-run {args.dagger_run}" if args.dagger_run else ""])
  return (f"python -m research.dagger_study --samples {args.samples} --rounds {args.rounds} --epochs "
          f"{args.epochs} --workers {args.workers}{options}")


def _write(args, rows, seconds) -> None:
  rounds = len(rows["dagger"]["rounds"]) if "dagger" in rows else args.rounds
  names = {"label": "behaviour cloning (label)", "set": "optimal-set labels", "dagger":
           f"DAgger ({rounds} rounds, set labels)"}
  begin, end = docs.markers(f"dagger-{args.samples // 1000}k")
  commands = sorted({row["command"] for row in rows.values() if "command" in row}) or [command(args)]
  lines = [begin, f"## Behaviour cloning, optimal sets and DAgger at {args.samples:,} samples", "",
           f"{datetime.date.today()}, {', '.join(f'`{c}`' for c in commands)} on {platform.machine()}, "
           f"{os.cpu_count()} cores (CPU only). {args.epochs} epochs per training (the best epoch by "
           f"validation macro-F1 for labels, set accuracy for sets); {args.flights} test flights, seed 0.", "",
           "| method | labelled samples | landed on platform | crashed | landed outside | did not land | "
           "test set accuracy | test macro-F1 | hours |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
  for key in [k for k in names if k in rows]:
    row = rows[key]
    o, t = row["eval"]["outcomes"], row["test"]
    lines.append(f"| {names[key]} | {row['samples']:,} | {100 * o['landed_on_platform']:.1f}% | "
                 f"{100 * o['crashed']:.1f}% | {100 * o['landed_outside']:.1f}% | {100 * o['did_not_land']:.1f}% | "
                 f"{100 * t['set_accuracy']:.1f}% | {100 * t['macro_f1']:.1f}% | {seconds[key] / 3600:.2f} |")
  for size, (landed, crashed) in THESIS.items():
    lines.append(f"| thesis, behaviour cloning | {size} | {landed}% | {crashed}% | - | - | - | - | - |")
  if "rounds" in rows.get("dagger", {}):
    lines += ["", "DAgger rounds (each on 200 test flights, seed 0):", "",
              "| round | oracle share | samples | landed | crashed |", "|---:|---:|---:|---:|---:|"]
    for r in rows["dagger"]["rounds"]:
      lines.append(f"| {r['round']} | {r['beta']:.2f} | {r['samples']:,} | "
                   f"{100 * r['outcomes']['landed_on_platform']:.1f}% | {100 * r['outcomes']['crashed']:.1f}% |")
  lines.append(end)
  docs.write_section(f"dagger-{args.samples // 1000}k", "\n".join(lines), docs.RESULTS)


def write_summary(root: pathlib.Path) -> None:
  """One table of every study under `root` (out/N k/study.json): landed / crashed by method and
  sample count, beside the thesis. Section `dagger-summary` of docs/research/results.md."""
  paths = sorted(root.glob("*k/study.json"), key=lambda p: int(p.parent.name[:-1]))
  studies = [json.loads(p.read_text())["rows"] for p in paths]
  begin, end = docs.markers("dagger-summary")
  lines = [begin, "## Side by side: landed on platform / crashed, by labelled samples", "",
           "From the sections below (each on the same 1,000 test flights, seed 0); `-`: not run.", "",
           "| method | " + " | ".join(p.parent.name for p in paths) + " |", "|---|" + "---:|" * len(paths)]
  for key, name in (("label", "behaviour cloning"), ("set", "optimal-set labels"), ("dagger", "DAgger")):
    outcomes = [rows[key]["eval"]["outcomes"] if key in rows else None for rows in studies]
    lines.append(f"| {name} | " + " | ".join(
        f"{100 * o['landed_on_platform']:.1f}% / {100 * o['crashed']:.1f}%" if o else "-" for o in outcomes) + " |")
  lines += ["", "The thesis, behaviour cloning: " + ", ".join(
      f"{size} {landed}% / {crashed}%" for size, (landed, crashed) in THESIS.items()) + ".", end]
  docs.write_section("dagger-summary", "\n".join(lines), docs.RESULTS)


if __name__ == "__main__":
  main()
