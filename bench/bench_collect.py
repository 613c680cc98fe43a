"""Collection benchmarks: labeller speed against the exact search, end-to-end samples/s for 1 and
2 workers with the time per stage, and peak memory for growing sample counts.

Run with `make bench`. Writes its section into docs/benchmarks.md between `collect` markers.
"""

import argparse
import datetime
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

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from research import docs  # noqa: E402
from tello_mj.oracle import costmap, labeller  # noqa: E402
from tello_mj.oracle.exact import exact_search  # noqa: E402
from tello_mj.pipeline import collect  # noqa: E402
from tello_mj.pipeline.dataset import compression_name  # noqa: E402
from tello_mj.sim import scene  # noqa: E402
from tello_mj.sim.config import RoomConfig  # noqa: E402
from tello_mj.sim.drone import Drone  # noqa: E402
from tello_mj.sim.stage import Stage  # noqa: E402

BEGIN, END = docs.markers("collect")


def labeller_rows(n_scenes: int) -> list[str]:
  stage = Stage()
  drone = Drone(stage.model, stage.data)
  fast_ms, exact_ms, nodes, same, unsolved = [], [], [], 0, []

  def best_of(search, repeats):  # this machine stalls now and then: the best of a few runs
    times = []
    for _ in range(repeats):
      costmap.cost_to_go.cache_clear()  # each run builds the room's map, as a room's first search does
      t0 = time.perf_counter()
      result = search(drone, params)
      times.append(time.perf_counter() - t0)
    return result, 1e3 * min(times)

  params = scene.sample_scene(RoomConfig(), np.random.default_rng([7, 0]))
  stage.load(params)
  labeller.search(drone, params)  # warm-up: numpy's first calls
  for i in range(n_scenes):
    params = scene.sample_scene(RoomConfig(), np.random.default_rng([7, i]))
    stage.load(params)
    drone.reset(scene.start_position(params), params.start.yaw)
    (fast, n_fast), t_fast = best_of(labeller.search, 3)
    (best, _, _), t_exact = best_of(lambda d, p: exact_search(d, p, max_nodes=100_000), 1)
    if fast is None:
      t0 = time.perf_counter()
      proven = labeller.proven_unreachable(drone, params)
      unsolved.append((t_fast, 1e3 * (time.perf_counter() - t0), proven))
      continue
    assert best is None or len(fast) >= len(best), i  # the exact search is the shortest
    same += best is not None and len(fast) == len(best)
    fast_ms.append(t_fast)
    exact_ms.append(t_exact)
    nodes.append(n_fast)
  q = lambda v, p: float(np.percentile(v, p))  # noqa: E731
  rows = [
      f"Optimal path from the landed start of {n_scenes} random scenes (0-10 obstacles, scene "
      f"`default_rng([7, i])`); {len(fast_ms)} solved by the labeller, {same} of them as short as the "
      "exact search's path (never shorter, asserted). Per scene the best of 3 runs (labeller, each "
      "building the room's cost-to-go map where it needs one) and 1 (exact, 100,000-node budget).",
      "",
      "| search | median ms | p90 ms | max ms |",
      "|---|---|---|---|",
      f"| `labeller.search` (first in a room) | {q(fast_ms, 50):.1f} | {q(fast_ms, 90):.1f} | {max(fast_ms):.1f} |",
      f"| `exact.exact_search` | {q(exact_ms, 50):.1f} | {q(exact_ms, 90):.1f} | {max(exact_ms):.1f} |",
      "",
      f"Labeller nodes expanded: median {q(nodes, 50):,.0f}, max {max(nodes):,}. ",
  ]
  if unsolved:
    rows[-1] += (f"{len(unsolved)} scenes have no path ({sum(u[2] for u in unsolved)} proven by the flood "
                 f"fill, at most {max(u[1] for u in unsolved):.0f} ms); the labeller's search gives up "
                 f"after at most {max(u[0] for u in unsolved):.0f} ms.")
  return rows


def collection_rate(samples: int, workers: int, repeats: int, optimal_sets: bool) -> tuple[float, dict]:
  rates, stages = [], {}
  for r in range(repeats):
    with tempfile.TemporaryDirectory() as tmp:
      t0 = time.perf_counter()
      config = collect.CollectConfig(samples=samples, seed=r, optimal_sets=optimal_sets)
      summary = collect.run(config, pathlib.Path(tmp) / "d.h5", workers=workers)
      rates.append(samples / (time.perf_counter() - t0))
      if r == 0:
        stages = summary["seconds"]
  return statistics.median(rates), stages


def _tree_rss_kb(pid: int) -> int:
  """Resident memory of a process and its descendants (kB), from /proc."""
  total, todo = 0, [pid]
  while todo:
    p = todo.pop()
    try:
      status = pathlib.Path(f"/proc/{p}/status").read_text()
      total += int(next(line.split()[1] for line in status.splitlines() if line.startswith("VmRSS")))
      for task in pathlib.Path(f"/proc/{p}/task").iterdir():
        todo += [int(c) for c in (task / "children").read_text().split()]
    except (OSError, StopIteration):
      pass
  return total


def peak_rss_mb(samples: int) -> float:
  with tempfile.TemporaryDirectory() as tmp:
    cmd = [sys.executable, "-m", "tello_mj.cli", "collect", "--samples", str(samples), "--workers", "2",
           "--single-labels", "--out", str(pathlib.Path(tmp) / "d.h5")]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    peak = 0
    while proc.poll() is None:
      peak = max(peak, _tree_rss_kb(proc.pid))
      time.sleep(0.2)
    if proc.returncode:
      raise RuntimeError(f"collect failed: {proc.returncode}")
  return peak / 1024


def main():
  parser = argparse.ArgumentParser(description=__doc__)
  parser.add_argument("--scenes", type=int, default=1000)
  parser.add_argument("--samples", type=int, default=10_000)
  parser.add_argument("--repeats", type=int, default=3)
  parser.add_argument("--memory", type=int, nargs="*", default=[10_000, 100_000])
  parser.add_argument("--no-write", action="store_true")
  args = parser.parse_args()
  lines = [BEGIN, "## Collection: labeller, throughput, memory", "",
           f"{datetime.date.today()}, `make bench` (`bench/bench_collect.py --scenes {args.scenes} "
           f"--samples {args.samples} --repeats {args.repeats}`), {platform.machine()}, "
           f"{os.cpu_count()} cores, MuJoCo {mujoco.__version__}, MUJOCO_GL={os.environ['MUJOCO_GL']}, "
           f"LP_NUM_THREADS={os.environ['LP_NUM_THREADS']}.", ""]
  lines += ["### Labeller", "", *labeller_rows(args.scenes), ""]
  print("\n".join(lines), flush=True)
  rows, rates = [], {}
  for optimal_sets in (False, True):
    for workers in (1, 2):
      rate, stages = collection_rate(args.samples, workers, args.repeats, optimal_sets)
      total = sum(stages.values())
      share = ", ".join(f"{k} {100 * v / total:.0f}%" for k, v in sorted(stages.items(), key=lambda kv: -kv[1]))
      hours = 1e6 / rate / 3600
      labels = "optimal sets (default)" if optimal_sets else "single labels (`--single-labels`)"
      rows.append(f"| {labels} | {workers} | {rate:,.0f} | {hours * 60:,.0f} min | {share} |")
      print(rows[-1], flush=True)
      rates[optimal_sets, workers] = rate
  lines += [f"### End-to-end collection (sophisticated, fisheye 160x120, {compression_name()})", "",
            f"`collect.run` of {args.samples:,} samples into a new file, median of {args.repeats} runs; "
            "the stage shares are of the time spent making and writing flights (first run; with 2 "
            "workers they add the two workers' time). The optimal sets cost up to three more searches "
            "a sample, bounded at the path's length (the `plan` stage); the `scene` stage holds the "
            "search from each flight's start, which builds the room's cost-to-go map where it needs one.", "",
            "| labels | workers | samples/s | projected 1M samples | time per stage |",
            "|---|---|---|---|---|", *rows, "",
            "Time with optimal sets against single labels: " + ", ".join(
                f"{rates[False, w] / rates[True, w]:.2f}x with {w} worker{'s' if w > 1 else ''}" for w in (1, 2)) + ".",
            ""]
  mem = [f"| {n:,} | {peak_rss_mb(n):,.0f} MB |" for n in args.memory]
  lines += ["### Memory", "", "Peak resident memory of `tello-mj collect --workers 2 --single-labels` and its workers "
            "(sum over the process tree, sampled every 0.2 s):", "", "| samples | peak RSS |", "|---|---|",
            *mem, END]
  section = "\n".join(lines)
  print("\n".join(lines[-6:]))
  if not args.no_write:
    docs.write_section("collect", section)


if __name__ == "__main__":
  main()
