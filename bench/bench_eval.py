"""Evaluation benchmark: wall time of `eval --flights N` with the shipped model (the recurrent
pilot), the thesis network shipped beside it, the optimal-path oracle and the searching oracle
(tello_mj.pipeline.searching), and time per stage.

    python -m bench.bench_eval --flights 1000 --workers 2 --repeats 3

Writes its section into docs/benchmarks.md between `eval` markers.
"""

import argparse
import datetime
import os
import platform
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

from research import docs  # noqa: E402
from tello_mj.models import SHIPPED_MODEL, THESIS_MODEL  # noqa: E402
from tello_mj.pipeline import evaluate, flight  # noqa: E402
from tello_mj.pipeline.searching import SearchingOracle  # noqa: E402
from train_jax.policy import ModelPolicy  # noqa: E402

BEGIN, END = docs.markers("eval")


def timed(config, policy, workers):
  t0 = time.perf_counter()
  records = evaluate.run(config, policy, workers=workers)
  wall = time.perf_counter() - t0
  stages = {k: sum(r["seconds"][k] for r in records) for k in records[0]["seconds"]}
  frames = sum(r["flight_length"] for r in records)
  landed = sum(r["outcome"] == "landed_on_platform" for r in records) / len(records)
  return wall, stages, frames, landed


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--flights", type=int, default=1000)
  parser.add_argument("--workers", type=int, default=2)
  parser.add_argument("--repeats", type=int, default=3)
  args = parser.parse_args()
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
