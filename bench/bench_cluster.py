"""Does the ray executor cost speed? `collect` samples/s with local workers against Ray actors on
this machine, an evaluation's flights/s, and how fast one driver writes streamed flights.

    python -m bench.bench_cluster

Collection: --samples samples with optimal sets (the default) into a new file, by --workers local
processes or --workers Ray actors of a Ray instance started here before the clocks (--workers
CPUs, no dashboard, its workers at the local workers' priority); the start-up of the workers or
actors (a rig each) is counted. Evaluation: --flights oracle flights. Medians of --repeats runs in
alternating order. Driver: 100 finished flights written into a dataset. Writes its section into
docs/cluster.md between `cluster` markers.
"""

import argparse
import datetime
import functools
import os
import pathlib
import platform
import statistics
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

from research import docs  # noqa: E402
from tello_mj.pipeline import cluster, collect, evaluate, parallel  # noqa: E402
from tello_mj.pipeline.dataset import compression_name  # noqa: E402
from tello_mj.pipeline.flight import OraclePolicy  # noqa: E402

EXECUTORS = {"local": parallel.LOCAL, "ray": parallel.Executor("ray")}


def samples_per_s(executor: parallel.Executor, samples: int, workers: int) -> float:
  with tempfile.TemporaryDirectory() as tmp:
    t0 = time.perf_counter()
    collect.run(collect.CollectConfig(samples=samples), pathlib.Path(tmp) / "d.h5", workers=workers,
                executor=executor)
    return samples / (time.perf_counter() - t0)


def flights_per_s(executor: parallel.Executor, flights: int, workers: int) -> float:
  t0 = time.perf_counter()
  evaluate.run(evaluate.EvalConfig(flights=flights), OraclePolicy(), workers=workers, executor=executor)
  return flights / (time.perf_counter() - t0)


def driver_samples_per_s(flights: list) -> float:
  """How fast one driver writes finished flights into a dataset (the ceiling of a streamed
  collection, whatever the number of actors)."""
  from tello_mj.pipeline.dataset import DatasetWriter
  with tempfile.TemporaryDirectory() as tmp:
    with DatasetWriter(pathlib.Path(tmp) / "d.h5", {"bench": 1}, flights[0].images.shape[1:]) as writer:
      t0 = time.perf_counter()
      for f in flights:
        writer.append(f)
      return sum(len(f) for f in flights) / (time.perf_counter() - t0)


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--samples", type=int, default=6000)
  parser.add_argument("--flights", type=int, default=300)
  parser.add_argument("--workers", type=int, default=2)
  parser.add_argument("--repeats", type=int, default=3)
  parser.add_argument("--note", default="", help="a sentence on the conditions (e.g. a shared machine)")
  parser.add_argument("--no-write", action="store_true")
  args = parser.parse_args()
  ray = cluster.connect(num_cpus=args.workers)
  sps = {k: [] for k in EXECUTORS}
  fps = {k: [] for k in EXECUTORS}
  for r in range(args.repeats):
    for kind in EXECUTORS if r % 2 == 0 else list(EXECUTORS)[::-1]:
      sps[kind].append(samples_per_s(EXECUTORS[kind], args.samples, args.workers))
      fps[kind].append(flights_per_s(EXECUTORS[kind], args.flights, args.workers))
  made = list(parallel.ordered(functools.partial(collect.Collector, collect.CollectConfig(samples=10**6)), 0, 100,
                               workers=args.workers))
  ray.shutdown()
  driver = statistics.median(driver_samples_per_s(made) for _ in range(args.repeats))
  # Paired ratios (ray / local of one repeat, run back to back) resist the machine's drift.
  sps_ratio = sorted(r / lo for r, lo in zip(sps["ray"], sps["local"]))
  fps_ratio = sorted(r / lo for r, lo in zip(fps["ray"], fps["local"]))
  sps = {k: statistics.median(v) for k, v in sps.items()}
  fps = {k: statistics.median(v) for k, v in fps.items()}
  begin, end = docs.markers("cluster")
  lines = [begin, "## Measured on this machine: Ray actors against local workers", "",
           f"{datetime.date.today()}, `python -m bench.bench_cluster --samples {args.samples} --flights "
           f"{args.flights} --workers {args.workers} --repeats {args.repeats}` on {platform.machine()}, "
           f"{os.cpu_count()} cores, Ray {ray.__version__} (a local instance of {args.workers} CPUs); medians "
           f"of {args.repeats} runs in alternating order, start-up of the workers or actors counted."
           + (f" {args.note}" if args.note else ""), "",
           f"| executor, {args.workers} workers | collection samples/s (optimal sets) | oracle evaluation flights/s |",
           "|---|---:|---:|"]
  for k in EXECUTORS:
    lines.append(f"| {k} | {sps[k]:,.0f} | {fps[k]:,.1f} |")
  lines.append(f"| ray / local: median of the {args.repeats} paired runs (range) | "
               f"{statistics.median(sps_ratio):.2f}x ({sps_ratio[0]:.2f}-{sps_ratio[-1]:.2f}) | "
               f"{statistics.median(fps_ratio):.2f}x ({fps_ratio[0]:.2f}-{fps_ratio[-1]:.2f}) |")
  per_flight = sum(len(f) for f in made) / len(made)
  lines += ["", f"One driver writes streamed flights at {driver:,.0f} samples/s (100 flights of {per_flight:.1f} "
            f"samples on average, images compressed by {compression_name()}, two flushes a flight): the ceiling of one "
            f"collection, {driver / (sps['ray'] / args.workers):.1f} actors' worth at the rate per actor above.", end]
  section = "\n".join(lines)
  print(section)
  if not args.no_write:
    docs.write_section("cluster", section, docs.DOCS.with_name("cluster.md"))


if __name__ == "__main__":
  main()
