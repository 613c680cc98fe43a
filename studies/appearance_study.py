"""Does a pilot trained on one grey room depend on it? Models flown on the same 1,000 test rooms
under the default look, random looks and held-out looks (tello_mj.sim.appearance).

    python studies/appearance_study.py --samples 25000 --epochs 8 --workers 2

Models: the shipped one (as it is), and the thesis network trained by behaviour cloning (target
set, seed 0, the best epoch by validation set accuracy) on --samples oracle samples collected
with `--appearance default` and with `--appearance random` (collection seed 0, the same rooms'
geometry). Each flies --flights test rooms (seed 0) under each look. A rerun reuses finished
collections, trainings and evaluations (out/...); rows go to out/study.json. Writes section
`appearance` of docs/results.md.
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
import docs  # noqa: E402
from tello_mj.cli.common import SHIPPED_MODEL  # noqa: E402
from tello_mj.pipeline import collect, evaluate, report  # noqa: E402
from train_jax import train  # noqa: E402
from train_jax.policy import ModelPolicy  # noqa: E402

LOOKS = ("default", "random", "heldout")


def outcomes(model: pathlib.Path, look: str, flights: int, workers: int, out: pathlib.Path) -> dict:
  path = out / f"eval-{look}.json"
  if not path.exists():
    records = evaluate.run(evaluate.EvalConfig(flights=flights, appearance=look), ModelPolicy(model, "fisheye"),
                           workers=workers)
    path.write_text(json.dumps(report.summarize(records, {})["outcomes"]))
  return json.loads(path.read_text())


def trained(args, look: str) -> pathlib.Path:
  """A thesis network trained on --samples oracle samples of `look` rooms."""
  run = args.out / f"bc-{look}"
  data = args.out / f"data-{look}.h5"
  collect.run(collect.CollectConfig(samples=args.samples, appearance=look), data, workers=args.workers)
  if not (run / "metrics.json").exists():
    config = train.TrainConfig(epochs=args.epochs, patience=args.epochs, target="set")
    train.fit(config, data, run, resume=(run / "checkpoint.npz").exists())
  return run


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--samples", type=int, default=25_000)
  parser.add_argument("--epochs", type=int, default=8)
  parser.add_argument("--flights", type=int, default=1000)
  parser.add_argument("--workers", type=int, default=2)
  parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/appearance"))
  parser.add_argument("--no-write", action="store_true", help="do not write docs/results.md")
  args = parser.parse_args()
  args.out.mkdir(parents=True, exist_ok=True)
  models = {"shipped": SHIPPED_MODEL, "bc-default": trained(args, "default"), "bc-random": trained(args, "random")}
  rows = {}
  for name, model in models.items():
    (args.out / "evals" / name).mkdir(parents=True, exist_ok=True)
    rows[name] = {look: outcomes(model, look, args.flights, args.workers, args.out / "evals" / name) for look in LOOKS}
    print(name, json.dumps(rows[name]), flush=True)
  (args.out / "study.json").write_text(json.dumps({"rows": rows, "samples": args.samples}, indent=1))
  if not args.no_write:
    write(args, rows)


def write(args, rows: dict) -> None:
  begin, end = docs.markers("appearance")
  lines = [begin, "## Room looks: a pilot trained in the grey room, and one trained on random looks", "",
           f"{datetime.date.today()}, `python studies/appearance_study.py --samples {args.samples} --epochs "
           f"{args.epochs} --flights {args.flights} --workers {args.workers}` on {platform.machine()}, "
           f"{os.cpu_count()} cores (CPU only). The same {args.flights} test rooms (seed 0) under each look; "
           "`bc-default` and `bc-random`: the thesis network by behaviour cloning (target set) on "
           f"{args.samples:,} oracle samples of default or random looks; `heldout` looks are never drawn "
           "in training.", "",
           "| model | " + " | ".join(f"{look}: landed / crashed" for look in LOOKS) + " | held-out / default landed |",
           "|---|" + "---:|" * (len(LOOKS) + 1)]
  for name, row in rows.items():
    cells = [f"{100 * row[look]['landed_on_platform']:.1f}% / {100 * row[look]['crashed']:.1f}%" for look in LOOKS]
    ratio = row["heldout"]["landed_on_platform"] / max(row["default"]["landed_on_platform"], 1e-9)
    lines.append(f"| {name} | " + " | ".join(cells) + f" | {ratio:.2f} |")
  lines.append(end)
  docs.write_section("appearance", "\n".join(lines), docs.RESULTS)


if __name__ == "__main__":
  main()
