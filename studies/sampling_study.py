"""A trained model flown by sampling its softmax instead of taking the most likely command.

    python studies/sampling_study.py --model tello_mj/models/tello-fisheye --temperatures 0,0.15,0.25,0.5,1

A memoryless network that turns in place to the command limit is stuck in a loop a deterministic
policy cannot leave; sampling p_i ~ exp(logit_i / T) can. Temperature 0 is the usual argmax. Draws
come from rng([seed, flight, step]), so the flights do not depend on the worker count. Writes a
section `sampling` into docs/results.md.
"""

import argparse
import datetime
import os
import pathlib
import platform
import sys

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

import numpy as np  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tools"))  # docs.py
import docs  # noqa: E402
from tello_mj.pipeline import evaluate, flight, report  # noqa: E402
from train_jax.policy import Policy  # noqa: E402


class SampledPolicy(flight.Policy):
  """The model's command drawn from softmax(logits / temperature); argmax at temperature 0."""

  def __init__(self, directory: pathlib.Path, temperature: float, seed: int = 0):
    self.policy = Policy(directory, camera="fisheye")
    self.temperature, self.seed = temperature, seed
    self.name = f"{directory} at temperature {temperature}"

  def __call__(self, obs: flight.Observation) -> int:
    z = self.policy.logits(np.asarray(obs.image)[None], np.asarray(obs.sensors)[None],
                           np.asarray(obs.prev_commands)[None])[0].astype(np.float64)
    if self.temperature == 0:
      return int(np.argmax(z))
    p = np.exp((z - z.max()) / self.temperature)
    rng = np.random.default_rng([self.seed, obs.flight, obs.step])
    return int(rng.choice(len(p), p=p / p.sum()))


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--model", type=pathlib.Path, default=pathlib.Path("tello_mj/models/tello-fisheye"))
  parser.add_argument("--temperatures", default="0,0.15,0.25,0.5,1")
  parser.add_argument("--flights", type=int, default=1000)
  parser.add_argument("--workers", type=int, default=2)
  args = parser.parse_args()
  temperatures = [float(t) for t in args.temperatures.split(",")]
  if any(t < 0 for t in temperatures):
    parser.error("temperatures must be >= 0")
  rows = []
  for t in temperatures:
    records = evaluate.run(evaluate.EvalConfig(flights=args.flights),
                           SampledPolicy(args.model, t), workers=args.workers)
    rows.append((t, report.summarize(records, {})["outcomes"]))
    print(t, rows[-1][1], flush=True)
  begin, end = docs.markers("sampling")
  lines = [begin, "## Sampling the policy instead of its most likely command", "",
           f"{datetime.date.today()}, `python studies/sampling_study.py --model {args.model} --temperatures "
           f"{args.temperatures} --flights {args.flights}` on {platform.machine()}, {os.cpu_count()} cores; "
           f"{args.flights} test flights, seed 0.", "",
           "| temperature | landed on platform | crashed | landed outside | did not land |",
           "|---:|---:|---:|---:|---:|"]
  for t, o in rows:
    lines.append(f"| {t:g}{' (argmax)' if t == 0 else ''} | {100 * o['landed_on_platform']:.1f}% | "
                 f"{100 * o['crashed']:.1f}% | {100 * o['landed_outside']:.1f}% | {100 * o['did_not_land']:.1f}% |")
  lines.append(end)
  docs.write_section("sampling", "\n".join(lines), docs.RESULTS)


if __name__ == "__main__":
  main()
