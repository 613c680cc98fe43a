"""A trained model flown by sampling its softmax instead of taking the most likely command.

    python -m research.sampling_study --model tello_mj/models/tello-fisheye-thesis --temperatures 0,0.15,0.25,0.5,1
    python -m research.sampling_study --model tello_mj/models/tello-fisheye-random --temperatures 0,0.5,1 \\
        --flights 500 --split validation --appearance heldout

A pilot that turns in place to the command limit is stuck in a loop a deterministic policy cannot
leave; sampling p_i ~ exp(logit_i / T) can. Temperature 0 is the usual argmax. Draws come from
rng([seed, flight, step]), so the flights do not depend on the worker count; a recurrent model
starts every flight from h = 0. Each run (model, split, look) is a row of
research/measurements/sampling.json (in git, so a later run adds rows); section `sampling` of
docs/research/results.md is written from that file (`--write-only`: from the file alone).
"""

import argparse
import datetime
import os
import pathlib
import platform

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

import numpy as np  # noqa: E402

from research import (
  docs,  # noqa: E402
  study_common,  # noqa: E402
)
from tello_mj.pipeline import evaluate, flight, report  # noqa: E402
from tello_mj.sim.appearance import MODES  # noqa: E402
from train_jax.policy import Policy  # noqa: E402

VERSION = 1  # of the measurement file
MEASUREMENTS = pathlib.Path(__file__).resolve().parent / "measurements" / "sampling.json"


class SampledPolicy(flight.Policy):
  """The model's command drawn from softmax(logits / temperature); argmax at temperature 0."""

  def __init__(self, directory: pathlib.Path, temperature: float, seed: int = 0):
    self.policy = Policy(directory, camera="fisheye")
    self.temperature, self.seed = temperature, seed
    self.name = f"{directory} at temperature {temperature}"

  def reset(self) -> None:
    self.policy.reset()  # a recurrent model's next flight starts from h = 0

  def __call__(self, obs: flight.Observation) -> int:
    z = self.policy.logits(np.asarray(obs.image)[None], np.asarray(obs.sensors)[None],
                           np.asarray(obs.prev_commands)[None])[0].astype(np.float64)
    if self.temperature == 0:
      return int(np.argmax(z))
    p = np.exp((z - z.max()) / self.temperature)
    rng = np.random.default_rng([self.seed, obs.flight, obs.step])
    return int(rng.choice(len(p), p=p / p.sum()))


def row_key(model: pathlib.Path, split: str, look: str) -> str:
  return f"{pathlib.Path(model).name} {split} {look}"


def section(study: dict) -> str:
  """Section `sampling` of docs/research/results.md from the measurement file: a table per row."""
  begin, end = docs.markers("sampling")
  lines = [begin, "## Sampling the policy instead of its most likely command", ""]
  for key, row in study["rows"].items():
    model = key.split()[0]
    lines += [f"`{model}`, {row['flights']} {row['split']} flights (seed 0), {row['appearance']} looks: "
              f"{row['measured']}, `{row['command']}` on {row['machine']}"
              + (f". {row['note']}" if row.get("note") else "") + ".", "",
              "| temperature | landed on platform | crashed | landed outside | did not land |",
              "|---:|---:|---:|---:|---:|"]
    for t, o in row["temperatures"]:
      lines.append(f"| {t:g}{' (argmax)' if t == 0 else ''} | {100 * o['landed_on_platform']:.1f}% | "
                   f"{100 * o['crashed']:.1f}% | {100 * o['landed_outside']:.1f}% | {100 * o['did_not_land']:.1f}% |")
    lines.append("")
  return "\n".join(lines[:-1] + [end])


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--model", type=pathlib.Path, default=pathlib.Path("tello_mj/models/tello-fisheye"))
  parser.add_argument("--temperatures", default="0,0.15,0.25,0.5,1")
  parser.add_argument("--flights", type=int, default=1000)
  parser.add_argument("--split", choices=tuple(flight.ROOM_STREAMS), default="test")
  parser.add_argument("--appearance", choices=MODES, default="default")
  parser.add_argument("--workers", type=int, default=2)
  parser.add_argument("--measurements", type=pathlib.Path, default=MEASUREMENTS)
  parser.add_argument("--write-only", action="store_true",
                      help="write docs/research/results.md from the measurement file")
  args = parser.parse_args()
  study = study_common.load(args.measurements, VERSION, {"rows": {}}, "measure its rows again into a new file")
  if not args.write_only:
    try:
      temperatures = [float(t) for t in args.temperatures.split(",")]
    except ValueError:
      parser.error(f"temperatures must be comma-separated numbers, got {args.temperatures!r}")
    if any(t < 0 for t in temperatures):
      parser.error("temperatures must be >= 0")
    config = evaluate.EvalConfig(flights=args.flights, split=args.split, appearance=args.appearance)
    rows = []
    for t in temperatures:
      records = evaluate.run(config, SampledPolicy(args.model, t), workers=args.workers)
      rows.append((t, report.summarize(records, {})["outcomes"]))
      print(t, rows[-1][1], flush=True)
    command = (f"python -m research.sampling_study --model {args.model} --temperatures {args.temperatures} "
               f"--flights {args.flights}" + ("" if args.split == "test" else f" --split {args.split}")
               + ("" if args.appearance == "default" else f" --appearance {args.appearance}"))
    study["rows"][row_key(args.model, args.split, args.appearance)] = {
        "temperatures": rows, "flights": args.flights, "split": args.split, "appearance": args.appearance,
        "measured": str(datetime.date.today()), "command": command,
        "machine": f"{platform.machine()}, {os.cpu_count()} cores"}
    study_common.save(args.measurements, study)
  docs.write_section("sampling", section(study), docs.RESULTS)


if __name__ == "__main__":
  main()
