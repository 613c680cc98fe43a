"""Evaluation benchmark: wall time of `eval --flights N` with the shipped model (the recurrent
pilot), the thesis network shipped beside it, the optimal-path oracle and the searching oracle
(tello_mj.pipeline.searching), and time per stage.

    python -m bench.bench_eval --flights 1000 --workers 2 --repeats 3
    python -m bench.bench_eval --lockstep --flights 1000 --workers 2 --repeats 3

Writes its section into docs/benchmarks.md between `eval` markers. With `--lockstep` it measures
instead the models flown one flight at a time against `--batch-flights` flights side by side
(tello_mj.pipeline.lockstep), in turns, checks that the records are the same, and times the
start-up (`tello-mj eval --flights 1` once its compiled code is on disk): the `eval-lockstep` section.
"""

import argparse
import datetime
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

from research import docs  # noqa: E402
from tello_mj.cli.common import BATCH_FLIGHTS  # noqa: E402
from tello_mj.models import SHIPPED_MODEL, THESIS_MODEL  # noqa: E402
from tello_mj.pipeline import evaluate, flight  # noqa: E402
from tello_mj.pipeline.searching import SearchingOracle  # noqa: E402
from train_jax.policy import ModelPolicy  # noqa: E402

BEGIN, END = docs.markers("eval")


def timed(config, policy, workers, batch_flights=1, keep=False):
  t0 = time.perf_counter()
  records = evaluate.run(config, policy, workers=workers, batch_flights=batch_flights)
  wall = time.perf_counter() - t0
  stages = {k: sum(r["seconds"][k] for r in records) for k in records[0]["seconds"]}
  frames = sum(r["flight_length"] for r in records)
  landed = sum(r["outcome"] == "landed_on_platform" for r in records) / len(records)
  if keep:
    return wall, stages, frames, landed, [{k: v for k, v in r.items() if k != "seconds"} for r in records]
  return wall, stages, frames, landed


def start_up(repeats: int) -> list[float]:
  """Wall seconds of `tello-mj eval --flights 1` of the shipped model, its compiled code on disk
  (one run first fills the cache)."""
  walls = []
  with tempfile.TemporaryDirectory() as out:
    for k in range(repeats + 1):
      t0 = time.perf_counter()
      subprocess.run([sys.executable, "-m", "tello_mj.cli", "eval", "--flights", "1", "--out", out],
                     check=True, capture_output=True)
      walls.append(time.perf_counter() - t0)
  return walls[1:]


def lockstep(args) -> None:
  config = evaluate.EvalConfig(flights=args.flights)
  policies = {"shipped model": ModelPolicy(SHIPPED_MODEL, "fisheye"),
              "thesis network (tello-fisheye-thesis)": ModelPolicy(THESIS_MODEL, "fisheye")}
  rows = []
  for name, policy in policies.items():
    runs = {1: [], args.batch_flights: []}
    for _ in range(args.repeats):  # in turns: the machine's load drifts
      for n in runs:
        runs[n].append(timed(config, policy, args.workers, n, keep=True))
        print(name, n, f"{runs[n][-1][0]:.1f} s", {k: round(v, 1) for k, v in runs[n][-1][1].items()}, flush=True)
    same = all(r[4] == runs[1][0][4] for rs in runs.values() for r in rs)
    medians = {n: statistics.median(r[0] for r in rs) for n, rs in runs.items()}
    policy_s = {n: statistics.median(r[1]["policy"] for r in rs) for n, rs in runs.items()}
    rows.append((name, medians, policy_s, runs[1][0][2], runs[1][0][3], same))
  walls = start_up(args.repeats)
  n = args.batch_flights
  lines = [docs.markers("eval-lockstep")[0], "## Evaluation: flights in lockstep", "",
           f"{datetime.date.today()}, `python -m bench.bench_eval --lockstep --flights {args.flights} --workers "
           f"{args.workers} --repeats {args.repeats}` on {platform.machine()}, {os.cpu_count()} cores, "
           f"MUJOCO_GL={os.environ['MUJOCO_GL']}. Median wall time of {args.repeats} runs of each, flown in "
           "turns (workers started, JAX compiled); policy time summed over the workers.", "",
           f"| policy | flights | commands | wall, 1 at a time | wall, {n} side by side | ratio | policy time, 1 "
           f"| policy time, {n} | same records | landed on platform |",
           "|---|---:|---:|---:|---:|---:|---:|---:|---|---:|"]
  for name, medians, policy_s, frames, landed, same in rows:
    lines.append(f"| {name} | {args.flights:,} | {frames:,} | {medians[1]:.1f} s | {medians[n]:.1f} s | "
                 f"{medians[1] / medians[n]:.2f}x | {policy_s[1]:.1f} s | {policy_s[n]:.1f} s | "
                 f"{'yes' if same else 'NO'} | {100 * landed:.1f}% |")
  lines += ["", f"`tello-mj eval --flights 1` of the shipped model, its compiled code on disk: median "
            f"{statistics.median(walls):.1f} s of {len(walls)} runs (all: {', '.join(f'{w:.1f}' for w in walls)} s), "
            "from the command to its report.", docs.markers("eval-lockstep")[1]]
  docs.write_section("eval-lockstep", "\n".join(lines))


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--flights", type=int, default=1000)
  parser.add_argument("--workers", type=int, default=2)
  parser.add_argument("--repeats", type=int, default=3)
  parser.add_argument("--lockstep", action="store_true", help="one flight at a time against --batch-flights")
  parser.add_argument("--batch-flights", type=int, default=BATCH_FLIGHTS)
  args = parser.parse_args()
  if args.lockstep:
    return lockstep(args)
  config = evaluate.EvalConfig(flights=args.flights)
  policies = {"shipped model": ModelPolicy(SHIPPED_MODEL, "fisheye"),
              "thesis network (tello-fisheye-thesis)": ModelPolicy(THESIS_MODEL, "fisheye"),
              "oracle": flight.OraclePolicy(),
              "searching oracle": SearchingOracle()}
  rows = []
  for name, make in policies.items():
    runs = [timed(config, make, args.workers) for _ in range(args.repeats)]
    walls = [r[0] for r in runs]
    wall, stages, frames, landed = runs[walls.index(statistics.median(walls))]
    rows.append((name, wall, stages, frames, landed))
    print(name, f"{wall:.1f} s", {k: round(v, 1) for k, v in stages.items()}, frames, landed, flush=True)
  lines = [BEGIN, "## Evaluation: closed-loop test flights", "",
           f"{datetime.date.today()}, `python -m bench.bench_eval --flights {args.flights} --workers "
           f"{args.workers} --repeats {args.repeats}` on {platform.machine()}, {os.cpu_count()} cores, "
           f"MUJOCO_GL={os.environ['MUJOCO_GL']}. Median wall time of {args.repeats} runs (each starts "
           "its workers: GL contexts, JAX import and compilation included); stage times are summed "
           "over the workers for that run.", "",
           "| policy | flights | wall time | commands (= frames) | scene + BFS | render | policy | fly "
           "| landed on platform |",
           "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
  for name, wall, s, frames, landed in rows:
    total = sum(s.values())
    share = {k: f"{v:.1f} s ({100 * v / total:.0f}%)" for k, v in s.items()}
    lines.append(f"| {name} | {args.flights:,} | {wall:.1f} s | {frames:,} | {share['scene']} | "
                 f"{share['render']} | {share['policy']} | {share['fly']} | {100 * landed:.1f}% |")
  per_command = {name: 1000 * s["policy"] / frames for name, _, s, frames, _ in rows}
  lines += ["", "Policy time per command: " + ", ".join(f"{name} {ms:.2f} ms" for name, ms in per_command.items())
            + " (the searching oracle's includes a cost-to-go map per candidate, made in the flights where it "
            "must search).", END]
  docs.write_section("eval", "\n".join(lines))


if __name__ == "__main__":
  main()
