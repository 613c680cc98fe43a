"""Per step, by the floor's tint: how well an appearance-study row's pilot fits its own training
flights.

    python -m research.floor_fit_study --models recurrent-tuned-teacher-dagger-twins-exposure-darkfloor-augment

The look factors study finds the random-look pilots losing the rooms of dark floors in flight. This
one asks whether they fit those frames at all: a DAgger row's last model runs over every flight of
its own dataset whose look was drawn (the grey twins of `--twins` left out), each flight from a
fresh memory, as it flew; each flight's room is drawn again from its seed and redraws (its stored
obstacle count must match) for its floor's tint. Per quarter of the floors' grey over the flights:
set accuracy (the command is one the teacher would give) and each command's recall. The row's
folders come from `--out`, as the appearance study left them (trained there where missing).
Measurements: research/measurements/floor_fit.json; section `floor-fit` of docs/research/results.md
(`--write-only`: from the file alone).
"""

import argparse
import datetime
import os
import pathlib
import platform

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from research import (
  appearance_study,  # noqa: E402
  docs,  # noqa: E402
  look_factors_study,  # noqa: E402
  study_common,  # noqa: E402
)
from tello_mj import actions  # noqa: E402
from tello_mj.pipeline import dagger, dataset, flight  # noqa: E402
from tello_mj.sim import scene  # noqa: E402
from tello_mj.sim.config import RoomConfig  # noqa: E402

MEASUREMENTS = pathlib.Path(__file__).resolve().parent / "measurements" / "floor_fit.json"
VERSION = 1  # of the measurement file


def floor_grey(config: dict, record) -> float:
  """The grey of the floor's tint in the room of DAgger flight `record` (a row of the dataset's
  `flights`), drawn again from its seed and redraws; AssertionError if its obstacles differ."""
  round_index = int(record["round"])
  k = int(record["index"]) - round_index * dagger.ROUND_STRIDE  # (how dagger numbers a round's flights)
  rng = flight.dagger_rng(config["seed"], round_index, k)
  for _ in range(int(record["redraws"]) + 1):
    params = scene.sample_scene(RoomConfig(**{**config["room"], "size": tuple(config["room"]["size"])}), rng,
                                appearance=config["appearance"])
  assert len(params.obstacles) == int(record["n_obstacles"]), f"flight {record['index']}: another room"
  return look_factors_study.luma(params.appearance.surface("floor").rgb)


def fitted(flights: list[tuple]) -> list[dict]:
  """(floor grey, labels, optimal masks, predictions) per flight -> per quarter of floor grey over the
  flights (look_factors_study.quarters: closed below, the last closed above too): its range,
  flights, steps, set accuracy and each command's recall as [hits, steps of that label]."""
  edges, which = look_factors_study.quarters(np.array([f[0] for f in flights]))
  out = []
  for q in range(len(edges) - 1):
    chosen = [f for f, w in zip(flights, which) if w == q]
    labels, optimal, predicted = (np.concatenate([np.asarray(f[i]) for f in chosen]) for i in (1, 2, 3))
    out.append({"floor": [round(float(edges[q]), 4), round(float(edges[q + 1]), 4)], "flights": len(chosen),
                "steps": len(labels), "set_accuracy": round(float(np.mean((optimal >> predicted) & 1)), 4),
                "recall": {name: [int(np.sum((labels == a) & (predicted == a))), int(np.sum(labels == a))]
                           for a, name in enumerate(actions.NAMES)}})
  return out


def measure(run: pathlib.Path, model: pathlib.Path) -> list[dict]:
  """`fitted` for the model `model` over the drawn-look flights of DAgger run `run`'s dataset."""
  from train_jax.policy import Policy
  policy, flights = Policy(model, "fisheye"), []
  with dataset.Dataset(run / "data.h5") as data:
    config = data.config["dagger"]
    for record in data.flights[data.flights["twin_of"] < 0]:  # (not the grey twins)
      s, n = int(record["first_sample"]), int(record["n_samples"])
      rows = data.read(np.arange(s, s + n))
      policy.reset()
      predicted = [policy(rows["images"][i], rows["sensors"][i], rows["prev_commands"][i]) for i in range(n)]
      flights.append((floor_grey(config, record), rows["labels"], rows["optimal"], np.array(predicted)))
  return fitted(flights)


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--models", default="", help="comma-separated DAgger rows of research/appearance_study.py")
  study_common.add_row_options(parser, appearance_study.SAMPLES, MEASUREMENTS,
                                flights_help="as the appearance study (a row it must train)")
  args = parser.parse_args()
  study = study_common.load(args.measurements, VERSION, {"rows": {}}, "measure its rows again")
  names = [] if args.write_only else appearance_study.rows_named(args.models)
  for name in names:
    row = appearance_study.ROWS[name]
    if row.kind != "dagger" or row.settings.get("arch") != "recurrent":
      raise SystemExit(f"{name!r} is not a recurrent DAgger row: its dataset holds no DAgger flights")
    model, _ = appearance_study.trained(args, name)
    study["rows"][name] = {"quarters": measure(model.parent, model), "measured": str(datetime.date.today()),
                           "command": f"python -m research.floor_fit_study --models {name}",
                           "machine": f"{platform.machine()}, {os.cpu_count()} cores"}
    study_common.save(args.measurements, study)
    print(name, study["rows"][name]["quarters"], flush=True)
  docs.write_section("floor-fit", section(study), docs.RESULTS)


def percent(hits_steps) -> str:
  hits, steps = hits_steps
  return f"{100 * hits / steps:.1f}%" if steps else "-"


def section(study: dict) -> str:
  """Section `floor-fit` of docs/research/results.md from the measurement file."""
  begin, end = docs.markers("floor-fit")
  rows = study["rows"]
  lines = [begin, "## Per step, by the floor's tint: how a pilot fits its own training flights", "",
           (study_common.measured_by(rows.values()) + ". " if rows else "")
           + "Each appearance-study row's last model over the flights of its own dataset whose look was drawn "
           "(not the grey twins), each from a fresh memory, grouped by quarters of the floor's tint (grey: 0.299 R "
           "+ 0.587 G + 0.114 B) over those flights: set accuracy against the teacher's labels and each "
           "command's recall (the steps of that label it gives back). Training flights, not test rooms.", ""]
  for name, row in rows.items():
    lines += [f"`{name}`:", "", "| floor's tint, grey | flights | steps | set accuracy | "
              + " | ".join(actions.NAMES[1:]) + " |", "|---|---:|---:|---:|" + "---:|" * (len(actions.NAMES) - 1)]
    for q in row["quarters"]:
      lines.append(f"| {q['floor'][0]:.2f} to {q['floor'][1]:.2f} | {q['flights']} | {q['steps']:,} | "
                   f"{100 * q['set_accuracy']:.1f}% | " + " | ".join(percent(q["recall"][n]) for n in actions.NAMES[1:])
                   + " |")
    lines.append("")
  lines.append(end)
  return "\n".join(lines)


if __name__ == "__main__":
  main()
