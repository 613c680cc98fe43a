"""Compiled code kept on disk (train_jax.compiled.use_disk_cache): the wall time of one
`tello-mj train --arch recurrent` run with the cache off, into an empty cache (cold) and from the
cache that run filled (warm), and whether the three write the same model bit for bit.

    python -m bench.bench_compile_cache --samples 2000 --repeats 3

Writes its section into docs/benchmarks.md between `compile-cache` markers. Each repeat runs the
three in turn (off, cold, warm) on one collected file (collection seed 0), each in a fresh process
as a user's run is; a training run compiles its step once for every padded batch shape it meets.
"""

import argparse
import datetime
import hashlib
import os
import pathlib
import platform
import statistics
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

from research import docs  # noqa: E402
from tello_mj.pipeline import collect  # noqa: E402
from train_jax import compiled  # noqa: E402

MODES = ("off", "cold", "warm")


def train_once(data: pathlib.Path, out: pathlib.Path, cache: str, epochs: int) -> tuple[float, str]:
  """(wall seconds, sha256 of model.npz) of one training process with TELLO_MJ_COMPILE_CACHE=cache."""
  command = [sys.executable, "-m", "tello_mj.cli", "train", "--data", str(data), "--out", str(out),
             "--arch", "recurrent", "--epochs", str(epochs), "--patience", str(epochs)]
  t0 = time.perf_counter()
  subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                 env={**os.environ, compiled.CACHE_ENV: cache})
  return time.perf_counter() - t0, hashlib.sha256((out / "model.npz").read_bytes()).hexdigest()


def main():
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--samples", type=int, default=2000)
  parser.add_argument("--epochs", type=int, default=1)
  parser.add_argument("--repeats", type=int, default=3)
  parser.add_argument("--workers", type=int, default=2)
  parser.add_argument("--note", default="", help="a sentence on the conditions (e.g. a shared machine)")
  parser.add_argument("--no-write", action="store_true")
  args = parser.parse_args()
  seconds, hashes = {m: [] for m in MODES}, set()
  with tempfile.TemporaryDirectory() as tmp:
    tmp = pathlib.Path(tmp)
    data = tmp / "data.h5"
    collect.run(collect.CollectConfig(samples=args.samples), data, workers=args.workers)
    for r in range(args.repeats):
      cache = tmp / f"cache-{r}"
      for mode in MODES:
        s, digest = train_once(data, tmp / f"run-{r}-{mode}", "off" if mode == "off" else str(cache), args.epochs)
        seconds[mode].append(s)
        hashes.add(digest)
        print(f"repeat {r + 1}/{args.repeats} {mode}: {s:.1f} s", flush=True)
    files = sorted(cache.iterdir())
    size = sum(f.stat().st_size for f in files)
  median = {m: statistics.median(v) for m, v in seconds.items()}
  lines = [docs.markers("compile-cache")[0], "## Training: compiled code kept on disk", "",
           f"{datetime.date.today()}, `python -m bench.bench_compile_cache --samples {args.samples} --epochs "
           f"{args.epochs} --repeats {args.repeats}` on "
           f"{platform.machine()}, {os.cpu_count()} cores (CPU). "
           f"`tello-mj train --arch recurrent --epochs {args.epochs}` on {args.samples:,} oracle samples "
           "(collection seed 0), a fresh process each, wall time with `TELLO_MJ_COMPILE_CACHE=off`, into an "
           "empty cache (cold) and from the one that filled (warm); medians of "
           f"{args.repeats} repeats, the three in turn."
           + (f" {args.note}" if args.note else ""), "",
           "| cache | seconds | vs off |", "|---|---:|---:|"]
  lines += [f"| {m} | {median[m]:.1f} | {median[m] / median['off']:.2f}x |" for m in MODES]
  lines += ["", f"The warm runs load {len(files)} files ({size / 1e6:.1f} MB) instead of compiling. "
            + ("All runs wrote the same model.npz, bit for bit." if len(hashes) == 1 else
               f"The runs wrote {len(hashes)} different model.npz files."), docs.markers("compile-cache")[1]]
  section = "\n".join(lines)
  print(section)
  if not args.no_write:
    docs.write_section("compile-cache", section)
  if len(hashes) != 1:
    raise SystemExit("the cache changed the trained model")


if __name__ == "__main__":
  main()
