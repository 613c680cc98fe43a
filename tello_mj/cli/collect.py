"""`tello-mj collect`: collect a labelled dataset."""

import argparse
import pathlib
import sys

from tello_mj.cli.common import (
  PRESET_NAMES,
  CliError,
  add_appearance,
  add_workers_options,
  executor,
  goal_radius,
  parent_dir,
  samples,
  seed,
  writable_dir,
)
from tello_mj.sim import gl


def add(commands) -> None:
  col = commands.add_parser("collect", help="collect a labelled dataset (HDF5)",
                            description="Flies random scenes along their optimal paths and writes "
                            "images, sensors, previous commands and labels. Rerun the same command "
                            "to resume an interrupted collection.")
  col.add_argument("--samples", type=samples, required=True,
                   help="samples in the file: rerun with more to grow it (at most 100,000,000)")
  col.add_argument("--out", type=pathlib.Path, required=True, help="output .h5 file")
  col.add_argument("--method", choices=("sophisticated", "naive"), default="sophisticated",
                   help="sophisticated: whole optimal flights (default); naive: random poses")
  col.add_argument("--camera", choices=PRESET_NAMES, default="fisheye", help="camera preset")
  add_workers_options(col)
  col.add_argument("--seed", type=seed, default=0, help="collection seed, 0..2**63-1 (default 0)")
  col.add_argument("--single-labels", action="store_true",
                   help="store only the search's command, not the set of all optimal ones "
                   "(collection ~1.2x faster)")
  col.add_argument("--goal-radius", type=goal_radius, default=None,
                   help="the oracle lands within this of the platform centre, in m "
                   "(default 0.10; at most 0.30, the platform's half-width)")
  add_appearance(col)
  col.set_defaults(run=_collect)


def _collect(args: argparse.Namespace) -> None:
  from tello_mj.pipeline import dataset
  runner = executor(args)
  if args.out.is_dir():
    raise CliError(f"--out {args.out} is a directory; give the dataset's file name, e.g. {args.out / 'data.h5'}")
  writable_dir(parent_dir(args.out))
  # A bad existing file: one line, exit 2, untouched (inspect only reads).
  found = dataset.inspect(args.out) if args.out.exists() else {"n_samples": 0, "config": {}}
  start = found["n_samples"]
  gl.choose_backend()
  import numpy as np

  from tello_mj.actions import NAMES
  from tello_mj.pipeline import collect, files, plots, progress
  from tello_mj.sim.config import CameraConfig
  config = collect.CollectConfig(samples=args.samples, method=args.method, seed=args.seed,
                                 camera=CameraConfig(preset=args.camera),
                                 optimal_sets=not args.single_labels, appearance=args.appearance,
                                 **({} if args.goal_radius is None else {"goal_radius": args.goal_radius}))
  if start >= args.samples:
    print(f"{args.out} already holds {start:,} samples", file=sys.stderr)
  elif start and found["config"].get("samples", 0) < args.samples:
    print(f"growing {args.out} from {start:,} to {args.samples:,} samples", file=sys.stderr)
  elif start:
    print(f"resuming {args.out} at {start:,} samples", file=sys.stderr)
  bar = progress.Progress(args.samples, "collect", start=start)
  summary = collect.run(config, args.out, workers=args.workers, executor=runner,
                        progress=lambda n, f: bar.update(n, f"flights {f:,}"))
  bar.close()
  seconds = bar.seconds
  with dataset.Dataset(args.out) as data:
    counts = np.bincount(data.labels(), minlength=len(NAMES))
  png = args.out.with_suffix(".labels.png")
  files.write_png(png, plots.bar_chart(counts, NAMES, f"labels of {args.out.name}"))
  rate = (summary["samples"] - start) / max(seconds, 1e-9)
  print(f"collected {summary['samples']:,} samples in {summary['flights']:,} flights to {args.out}; "
        f"{seconds:.1f} s ({rate:,.0f} samples/s this run)")
  shares = ", ".join(f"{a} {c:,} ({100 * c / max(counts.sum(), 1):.1f}%)" for a, c in zip(NAMES, counts))
  print(f"labels: {shares}")
  print(f"label histogram: {png}")
