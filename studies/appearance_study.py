"""Does a pilot trained in one grey room depend on it? Models flown on the same 1,000 test rooms
under the default look, random looks and held-out looks (tello_mj.sim.appearance).

    python studies/appearance_study.py --samples 25000 --epochs 8 --workers 2

Models: the shipped one (as it is); the thesis network by behaviour cloning (`bc-*`: target set,
seed 0, the best epoch by validation set accuracy) on --samples oracle samples collected with
`--appearance default` and with `--appearance random` (collection seed 0: the same rooms'
geometry); and the thesis network by DAgger (`dagger-*`: --samples in 4 rounds, half of them the
oracle's in round 0, --epochs a round, the last round's model) with default and with random looks.
Each flies --flights test rooms (seed 0) under each look, and --val-flights validation rooms under
the default look: the one number a choice may look at (ship the randomised model if it lands within
one point of the shipped model there). A rerun reuses finished collections, trainings and
evaluations (out/...); rows go to out/study.json. Writes section `appearance` of docs/results.md.
"""

import argparse
import datetime
import json
import os
import pathlib
import platform
import sys

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tools"))  # docs.py
from memory_study import DAGGER_ROUNDS, dagger_run  # noqa: E402  (studies/, beside this script)

import docs  # noqa: E402
from tello_mj.cli.common import SHIPPED_MODEL  # noqa: E402
from tello_mj.pipeline import collect, evaluate, report  # noqa: E402
from train_jax import train  # noqa: E402
from train_jax.policy import ModelPolicy  # noqa: E402

LOOKS = ("default", "random", "heldout")


def outcomes(model: pathlib.Path, look: str, flights: int, split: str, workers: int, out: pathlib.Path) -> dict:
  path = out / f"eval-{split}-{look}.json"
  if not path.exists():
    config = evaluate.EvalConfig(flights=flights, split=split, appearance=look)
    records = evaluate.run(config, ModelPolicy(model, "fisheye"), workers=workers)
    path.write_text(json.dumps(report.summarize(records, {})["outcomes"]))
  return json.loads(path.read_text())


def behaviour_cloned(args, look: str) -> tuple[pathlib.Path, float]:
  """A thesis network trained on --samples oracle samples of `look` rooms; its training seconds."""
  run = args.out / f"bc-{look}"
  data = args.out / f"data-{look}.h5"
  collect.run(collect.CollectConfig(samples=args.samples, appearance=look), data, workers=args.workers)
  if not (run / "metrics.json").exists():
    config = train.TrainConfig(epochs=args.epochs, patience=args.epochs, target="set")
    train.fit(config, data, run, resume=(run / "checkpoint.npz").exists())
  return run, sum(e.get("seconds", 0.0) for e in json.loads((run / "history.json").read_text()))


def daggered(args, look: str) -> tuple[pathlib.Path, float]:
  """A thesis network by DAgger with --samples labelled samples of `look` rooms, as the memory
  study's `-dagger` rows: the last round's model and the seconds its rounds spent training."""
  return dagger_run(args.out / f"dagger-{look}", args.samples, args.epochs, args.flights, args.workers,
                    appearance=look)


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--samples", type=int, default=25_000)
  parser.add_argument("--epochs", type=int, default=8)
  parser.add_argument("--flights", type=int, default=1000)
  parser.add_argument("--val-flights", type=int, default=500)
  parser.add_argument("--workers", type=int, default=2)
  parser.add_argument("--models", default="shipped,bc-default,bc-random,dagger-default,dagger-random",
                      help="comma-separated, in the table's order")
  parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/appearance"))
  parser.add_argument("--no-write", action="store_true", help="do not write docs/results.md")
  args = parser.parse_args()
  args.out.mkdir(parents=True, exist_ok=True)
  study = args.out / "study.json"
  rows = json.loads(study.read_text())["rows"] if study.exists() else {}
  for name in args.models.split(","):
    if name == "shipped":
      model, train_s = SHIPPED_MODEL, None
    elif name.startswith(("bc-", "dagger-")):
      method, look = name.split("-", 1)
      model, train_s = (behaviour_cloned if method == "bc" else daggered)(args, look)
    else:
      raise SystemExit(f"unknown model {name!r}: shipped, bc-LOOK or dagger-LOOK")
    evals = args.out / "evals" / name
    evals.mkdir(parents=True, exist_ok=True)
    rows[name] = {"test": {look: outcomes(model, look, args.flights, "test", args.workers, evals) for look in LOOKS},
                  "validation": outcomes(model, "default", args.val_flights, "validation", args.workers, evals),
                  "train_s": train_s, "model": str(model)}
    study.write_text(json.dumps({"rows": rows, "samples": args.samples}, indent=1))
    print(name, json.dumps(rows[name]), flush=True)
  if not args.no_write:
    write(args, {name: rows[name] for name in args.models.split(",")})


def write(args, rows: dict) -> None:
  begin, end = docs.markers("appearance")
  shipped = rows.get("shipped", {}).get("validation", {}).get("landed_on_platform")
  lines = [begin, "## Room looks: pilots trained in the grey room and on random looks", "",
           f"{datetime.date.today()}, `python studies/appearance_study.py --samples {args.samples} --epochs "
           f"{args.epochs} --flights {args.flights} --val-flights {args.val_flights} --workers {args.workers}` on "
           f"{platform.machine()}, {os.cpu_count()} cores (CPU only). The same {args.flights} test rooms (seed 0) "
           "under each look (landed on the platform / crashed); `heldout` looks are never drawn in training. "
           f"`bc-*`: the thesis network by behaviour cloning (target set) on {args.samples:,} oracle samples of "
           f"default or random looks; `dagger-*`: DAgger with {args.samples:,} labelled samples in "
           f"{DAGGER_ROUNDS} rounds; `shipped`: the model shipped before this study (DAgger, 29,166 samples, "
           f"default looks). Validation: {args.val_flights} validation rooms, default look.", "",
           "| model | validation landed | " + " | ".join(f"test, {look}" for look in LOOKS)
           + " | held-out / default landed | training minutes |",
           "|---|" + "---:|" * (len(LOOKS) + 3)]
  for name, row in rows.items():
    test = row["test"]
    cells = [f"{100 * test[look]['landed_on_platform']:.1f}% / {100 * test[look]['crashed']:.1f}%" for look in LOOKS]
    ratio = test["heldout"]["landed_on_platform"] / max(test["default"]["landed_on_platform"], 1e-9)
    minutes = "-" if row["train_s"] is None else f"{row['train_s'] / 60:.0f}"
    lines.append(f"| {name} | {100 * row['validation']['landed_on_platform']:.1f}% | " + " | ".join(cells)
                 + f" | {ratio:.2f} | {minutes} |")
  landed = {n: {look: r["test"][look]["landed_on_platform"] for look in LOOKS} for n, r in rows.items()}
  lines.append("")
  for name in ("shipped", "bc-default", "dagger-default"):
    if name in landed:
      d = landed[name]
      lines.append(f"- `{name}` (default looks only) lands {100 * d['default']:.1f}% in the grey rooms, "
                   f"{100 * d['random']:.1f}% under random looks and {100 * d['heldout']:.1f}% under held-out "
                   f"ones ({d['heldout'] / d['default']:.2f}x; the target is 0.95x).")
  for method in ("bc", "dagger"):
    plain, rand = landed.get(f"{method}-default"), landed.get(f"{method}-random")
    if plain and rand:
      lines.append(f"- `{method}-random` against `{method}-default`: held-out looks {100 * rand['heldout']:.1f}% "
                   f"vs {100 * plain['heldout']:.1f}%, grey rooms {100 * rand['default']:.1f}% vs "
                   f"{100 * plain['default']:.1f}%.")
  if shipped is not None:
    within = [n for n, r in rows.items() if "random" in n
              and r["validation"]["landed_on_platform"] >= shipped - 0.01]
    lines.append("- Shipping (validation rooms, default look): randomised models within one point of the "
                 f"shipped model's {100 * shipped:.1f}%: {', '.join(within) if within else 'none'}"
                 + ("." if within else ", so the shipped model stays the default."))
  lines.append(end)
  docs.write_section("appearance", "\n".join(lines), docs.RESULTS)


if __name__ == "__main__":
  main()
