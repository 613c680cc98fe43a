"""Gymnasium environment steps/s, alone and as a 2-process AsyncVectorEnv, beside the evaluator's
commands/s with 1 and 2 workers, all flying the same policy (take off, then turn: 100 rendered
commands a flight).

    python -m bench.bench_envs --flights 20 --repeats 3

Writes a section `envs` into docs/benchmarks.md.
"""

import argparse
import datetime
import os
import platform
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")  # llvmpipe renders in the calling thread (docs/decisions.md)

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402

import tello_mj.envs as envs  # noqa: E402
from research import docs  # noqa: E402
from tello_mj import actions  # noqa: E402
from tello_mj.pipeline import evaluate, flight  # noqa: E402

BEGIN, END = docs.markers("envs")


class Spin(flight.Policy):
  def __call__(self, obs):
    return actions.TAKEOFF if obs.step == 0 else actions.CW


def env_rate(flights: int) -> float:
  with gymnasium.make(envs.ENV_ID) as env:
    env.reset(seed=0)
    steps, t0 = 0, time.perf_counter()
    for k in range(flights):
      obs, _ = env.reset(seed=k)
      done = False
      while not done:
        action = actions.TAKEOFF if obs["prev_commands"][0] == 0 else actions.CW
        obs, _, terminated, truncated, _ = env.step(action)
        steps, done = steps + 1, terminated or truncated
    return steps / (time.perf_counter() - t0)


def vector_rate(flights: int, n: int = 2) -> float:
  t0 = time.perf_counter()  # process start-up counted, as the evaluator's
  vector = gymnasium.vector.AsyncVectorEnv([lambda: gymnasium.make(envs.ENV_ID)] * n, context="spawn")
  try:
    obs, _ = vector.reset(seed=list(range(n)))
    steps = 0
    for _ in range(flights * 100 // n):  # autoreset: an ended flight starts the next
      action = np.where(obs["prev_commands"][:, 0] == 0, actions.TAKEOFF, actions.CW)
      obs, _, _, _, _ = vector.step(action)
      steps += n
    return steps / (time.perf_counter() - t0)
  finally:
    vector.close()


def eval_rate(flights: int, workers: int) -> float:
  t0 = time.perf_counter()
  records = evaluate.run(evaluate.EvalConfig(flights=flights), Spin(), workers=workers)
  return sum(r["flight_length"] for r in records) / (time.perf_counter() - t0)


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--flights", type=int, default=20)
  parser.add_argument("--repeats", type=int, default=3)
  parser.add_argument("--no-write", action="store_true", help="print only")
  args = parser.parse_args()
  median = lambda f: statistics.median(f() for _ in range(args.repeats))  # noqa: E731
  rows = [("environment, 1 process", median(lambda: env_rate(args.flights))),
          ("AsyncVectorEnv, 2 processes", median(lambda: vector_rate(args.flights))),
          ("evaluator, 1 worker", median(lambda: eval_rate(args.flights, 1))),
          ("evaluator, 2 workers", median(lambda: eval_rate(args.flights, 2)))]
  lines = [BEGIN, "## Gymnasium environment", "",
           f"{datetime.date.today()}, `python -m bench.bench_envs --flights {args.flights} --repeats "
           f"{args.repeats}` on {platform.machine()}, {os.cpu_count()} cores, Gymnasium {gymnasium.__version__}, "
           f"MUJOCO_GL={os.environ['MUJOCO_GL']}. Take off, then turn: 100 rendered commands a flight. "
           f"Medians of {args.repeats} runs; the start-up of the vector env's and the evaluator's "
           "processes is counted (the single environment is made before its clock starts).", "",
           "| runner | commands (env steps) / s |", "|---|---:|"]
  lines += [f"| {name} | {rate:,.0f} |" for name, rate in rows]
  lines.append(END)
  section = "\n".join(lines)
  print(section)
  if not args.no_write:
    docs.write_section("envs", section)


if __name__ == "__main__":
  main()
