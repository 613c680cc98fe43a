"""What each part of a room's look costs a pilot: the test flights under held-out looks, less one
part at a time.

    python -m research.look_parts_study --models tello-fisheye,recurrent-tuned-dagger-random-augment --workers 2

Each model is a row of research/appearance_study.py (found in --out, or trained there as that study
trains it). It flies the appearance study's test rooms (seed 0) under `heldout` looks without their
surfaces (textures and colours), their lights, their camera effects or their camera-mount jitter,
one part at a time (`tello-mj eval --appearance heldout --without PART`), and without one camera
effect at a time (tone, blur, noise, jpeg); a look without surfaces, lights, effects and jitter
renders the grey room's pixels, so the full look's and the grey room's columns are the appearance
study's own figures for the same rooms. Every figure goes to research/measurements/look_parts.json
(in git); section `look-parts` of docs/research/results.md is written from it and the appearance study's
file (`--write-only`: from the files alone).
"""

import argparse
import datetime
import json
import os
import pathlib
import platform

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

from research import (
  appearance_study,  # noqa: E402
  docs,  # noqa: E402
  study_common,  # noqa: E402
)
from tello_mj.sim.appearance import PARTS  # noqa: E402

MEASUREMENTS = pathlib.Path(__file__).resolve().parent / "measurements" / "look_parts.json"
VERSION = 1  # of the measurement file
LOOK = "heldout"  # the look the parts are taken from


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--models", default="tello-fisheye,recurrent-tuned-dagger-random-augment",
                      help="comma-separated rows of research/appearance_study.py")
  study_common.add_row_options(parser, appearance_study.SAMPLES, MEASUREMENTS)
  args = parser.parse_args()
  study = study_common.load(args.measurements, VERSION, {"rows": {}}, "measure its rows again (--measurements)")
  names = appearance_study.rows_named(args.models, args.write_only)
  command = (f"python -m research.look_parts_study --models {args.models} --samples {args.samples} "
             f"--flights {args.flights} --workers {args.workers}")
  for name in names:
    model, _ = appearance_study.trained(args, name)
    row_key = appearance_study.key(name, args.samples)
    evals = args.out / "evals" / row_key.replace("@", "-")
    evals.mkdir(parents=True, exist_ok=True)
    study["rows"][row_key] = {
        "without": {part: appearance_study.outcomes(model, LOOK, args.flights, "test", args.workers, evals, (part,))
                    for part in PARTS},
        "flights": args.flights, "measured": str(datetime.date.today()), "command": command,
        "machine": f"{platform.machine()}, {os.cpu_count()} cores"}
    study_common.save(args.measurements, study)
    print(row_key, json.dumps(study["rows"][row_key]), flush=True)
  looks = appearance_study.load(appearance_study.MEASUREMENTS)
  docs.write_section("look-parts", section(study, looks), docs.RESULTS)


def _cell(o: dict | None) -> str:
  return "-" if o is None else f"{100 * o['landed_on_platform']:.1f}% / {100 * o['crashed']:.1f}%"


def section(study: dict, looks: dict) -> str:
  """Section `look-parts` of docs/research/results.md from this study's rows and the appearance study's
  (`looks`: its measurement file), whose full-look and grey-room figures fly the same rooms."""
  begin, end = docs.markers("look-parts")
  rows = {k: r for k, r in study["rows"].items() if k in looks["rows"]}
  parts = [p for p in PARTS if any(p in r["without"] for r in rows.values())]
  lines = [begin, "## Which part of a held-out look costs a pilot its landings", "",
           study_common.measured_by(rows.values())
           + ". The appearance study's test rooms (seed 0) under held-out looks, less one part at a time "
           "(`tello-mj eval --appearance heldout --without PART`): surfaces (textures and colours), lights, camera "
           "effects (all of them; or one: tone for exposure and gamma, blur, noise, jpeg for its blocks) or the "
           "camera mount's jitter (tilt and field of view). A look without surfaces, lights, effects and jitter "
           "renders the grey room's pixels, so the first and last columns are the "
           "appearance study's figures for the same rooms; the parts act together, so what each gives back need not "
           "add up to the gap. Landed on the platform / crashed.", "",
           "| model | held-out look | " + " | ".join(f"without {p}" for p in parts) + " | grey room |",
           "|---|" + "---:|" * (len(parts) + 2)]
  for k, row in rows.items():
    test = looks["rows"][k]["test"]
    lines.append(f"| {k} | {_cell(test[LOOK])} | " + " | ".join(_cell(row["without"].get(p)) for p in parts)
                 + f" | {_cell(test['default'])} |")
  lines.append("")
  for k, row in rows.items():
    test = looks["rows"][k]["test"]
    full, grey = test[LOOK]["landed_on_platform"], test["default"]["landed_on_platform"]
    gains = {p: o["landed_on_platform"] - full for p, o in row["without"].items()}
    ranked = sorted((p for p in PARTS if p in gains), key=lambda p: -gains[p])
    lines.append(f"- `{k}` lands {100 * (grey - full):.1f} points less under held-out looks than in the grey room; "
                 "taking one part away changes that by " + ", ".join(f"{100 * gains[p]:+.1f} ({p})" for p in ranked)
                 + ".")
  lines.append(end)
  return "\n".join(lines)


if __name__ == "__main__":
  main()
