"""How bright and how sharp a room's look is, and how often a pilot lands in it: validation rooms
under drawn looks, by quarters of their first view's mean grey level and by their lens blur.

    python -m research.brightness_study --look random --workers 2

Each model is a row of research/appearance_study.py (found in --out, or trained there as that study
trains it; by default the twins recipe without and with the auto-exposure, MODELS). It flies
--flights validation rooms (seed 0, never the test rooms) under --look looks; each room's first
view is the camera frame at the drone's start pose raised to its takeoff height, with the look's
camera effects, the same frame for every model. The rooms are split into four quarters of that
frame's mean grey level (the same edges for every model) and each quarter's landings on the
platform are counted. A pilot that reads a dim room as well as a bright one lands as often in each
quarter. The same rooms are also grouped by the sigma of their look's lens blur (BLUR_BINS: none,
the random looks' range in halves, then what held-out looks add beyond it; appearance.MAX_BLUR:
random looks blur up to 0.8 px, held-out ones up to 1.2, half the rooms not at all), with each
bin's landings and its flights that never landed. Every figure goes to
research/measurements/brightness.json (in git); section `brightness` of docs/research/results.md is written
from it (`--write-only`: from the file alone).
"""

import argparse
import datetime
import json
import os
import pathlib
import platform

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

import numpy as np  # noqa: E402

from research import (
  appearance_study,  # noqa: E402
  docs,  # noqa: E402
  study_common,  # noqa: E402
)
from tello_mj.pipeline import evaluate, flight  # noqa: E402
from tello_mj.sim import appearance, scene  # noqa: E402
from tello_mj.sim.rig import Rig  # noqa: E402
from train_jax.policy import ModelPolicy  # noqa: E402

MEASUREMENTS = pathlib.Path(__file__).resolve().parent / "measurements" / "brightness.json"
VERSION = 2  # of the measurement file (2: the rooms' lens blur, the rows' landings by it)
QUARTERS = 4
SPLIT = "validation"
LOOK_NAMES = {"random": "Random", "heldout": "Held-out"}
_RANDOM_BLUR, _HELDOUT_BLUR = appearance.MAX_BLUR["random"], appearance.MAX_BLUR["heldout"]
BLUR_BINS = ((0.0, 0.0), (0.0, _RANDOM_BLUR / 2), (_RANDOM_BLUR / 2, _RANDOM_BLUR),  # px: none, then (lo, hi]:
             (_RANDOM_BLUR, _HELDOUT_BLUR))  # the random looks' blur in halves, then what held-out looks add
MODELS = ("recurrent-tuned-teacher-dagger-twins-random-augment",  # shipped as tello-fisheye-random until 2026-12-24
          "recurrent-tuned-teacher-dagger-twins-exposure-random-augment",  # and since
          "recurrent-tuned-teacher-dagger-twins-exposure-random-augment-blur",
          "recurrent-tuned-teacher-dagger-twins-exposure-random-augment-blur-looks")


def room(config: evaluate.EvalConfig, record: dict) -> scene.SceneParams:
  """The room evaluation flight `record` flew (its index and redraws), drawn again as the
  evaluator drew it: the same generator, the rooms it redrew drawn and dropped."""
  rng = flight.evaluation_rng(config.seed, record["flight"], config.split)
  for _ in range(record["redraws"] + 1):
    params = scene.sample_scene(config.room, rng, appearance=config.appearance)
  return params


def first_views(config: evaluate.EvalConfig, records: list[dict]) -> tuple[list[float], list[float], list[float]]:
  """Each record's room's first view (the camera at the start, at takeoff height, with the look's
  effects) and its grey twin's (the same pose in the grey room): their mean grey levels; and the
  sigma (px) of the room's lens blur."""
  means, grey, blur = [], [], []
  with Rig(config.room, config.drone, config.camera) as rig:
    for record in records:
      params = room(config, record)
      rig.load(params)
      rig.drone.reset(scene.start_position(params) + (0.0, 0.0, config.drone.takeoff_height), params.start.yaw)
      means.append(round(float(rig.camera.render(rig.stage.data).mean()), 2))
      grey.append(round(float(rig.render_grey().mean()), 2))
      blur.append(round(params.appearance.effects.blur, 4))
  return means, grey, blur


def by_quarter(means: list[float], landed: list[bool], edges: list[float]) -> list[dict]:
  """Landed share and room count of each quarter [edges[i], edges[i + 1]] of the first views' means
  (a room on an inner edge counts in the lower quarter)."""
  means, landed = np.asarray(means), np.asarray(landed, bool)
  which = np.clip(np.searchsorted(edges, means, side="left") - 1, 0, len(edges) - 2)
  return [{"rooms": int((which == q).sum()), "landed_on_platform": round(float(landed[which == q].mean()), 4)}
          for q in range(len(edges) - 1)]


def by_blur(blur: list[float], outcomes: list[str]) -> list[dict]:
  """Room count, landed share and share that did not land (None for an empty bin) of each of
  BLUR_BINS: no blur, then (lo, hi] px."""
  blur, outcomes = np.asarray(blur), np.asarray(outcomes)
  bins = []
  for lo, hi in BLUR_BINS:
    rooms = blur == 0 if hi == 0 else (blur > lo) & (blur <= hi)
    share = lambda outcome: round(float((outcomes[rooms] == outcome).mean()), 4) if rooms.any() else None  # noqa: E731
    bins.append({"rooms": int(rooms.sum()), "landed_on_platform": share("landed_on_platform"),
                 "did_not_land": share("did_not_land")})
  return bins


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--models", default=",".join(MODELS), help="comma-separated rows of research/appearance_study.py")
  parser.add_argument("--look", choices=("random", "heldout"), default="random")
  study_common.add_row_options(parser, appearance_study.SAMPLES, MEASUREMENTS, 500, "validation rooms (default 500)")
  args = parser.parse_args()
  study = study_common.load(args.measurements, VERSION, {"rooms": {}, "rows": {}}, "measure its rows again")
  names = appearance_study.rows_named(args.models, args.write_only)
  command = (f"python -m research.brightness_study --models {args.models} --look {args.look} --flights {args.flights} "
             f"--workers {args.workers}")
  config = evaluate.EvalConfig(flights=args.flights, split=SPLIT, appearance=args.look)
  for name in names:
    model, _ = appearance_study.trained(args, name)
    records = evaluate.run(config, ModelPolicy(model, "fisheye"), workers=args.workers)
    rooms = study["rooms"].get(args.look)
    if rooms is None or rooms["flights"] != args.flights:  # the rooms' first views: once per look
      study["rows"] = {k: r for k, r in study["rows"].items() if r["look"] != args.look}  # (other rooms' rows)
      means, grey, blur = first_views(config, records)
      rooms = study["rooms"][args.look] = {"flights": args.flights, "first_view_mean": means, "grey_twin_mean": grey,
                                           "blur": blur,
                                           "edges": [round(float(e), 2) for e in
                                                     np.quantile(means, np.linspace(0, 1, QUARTERS + 1))]}
    landed = [r["outcome"] == "landed_on_platform" for r in records]
    study["rows"][f"{name}/{args.look}"] = {
        "model": name, "look": args.look, "flights": args.flights,
        "landed_on_platform": round(float(np.mean(landed)), 4),
        "quarters": by_quarter(rooms["first_view_mean"], landed, rooms["edges"]),
        "blur": by_blur(rooms["blur"], [r["outcome"] for r in records]),
        "measured": str(datetime.date.today()), "command": command,
        "machine": f"{platform.machine()}, {os.cpu_count()} cores"}
    study_common.save(args.measurements, study)
    print(name, json.dumps(study["rows"][f"{name}/{args.look}"]), flush=True)
  docs.write_section("brightness", section(study), docs.RESULTS)


def section(study: dict) -> str:
  """Section `brightness` of docs/research/results.md from the measurement file."""
  begin, end = docs.markers("brightness")
  rows = study["rows"]
  lines = [begin, "## Dim and blurred rooms: landings by how bright and how sharp a look is", "",
           study_common.measured_by(rows.values())
           + f". The {SPLIT} rooms (seed 0; never the test rooms) under drawn looks, split into quarters by the "
           "mean grey level of each room's first view (the camera at the start, at takeoff height, with the look's "
           "camera effects; the same frames for every model). Landed on the platform in each quarter (its rooms); "
           "then the same rooms by the sigma of their look's lens blur: landed on the platform / did not land (its "
           f"rooms). Random looks blur half their rooms by up to {_RANDOM_BLUR:g} px, held-out looks by up to "
           f"{_HELDOUT_BLUR:g} px.",
           ""]
  for look, rooms in study["rooms"].items():
    edges = rooms["edges"]
    quarters = [f"{edges[q]:.0f}-{edges[q + 1]:.0f}" for q in range(len(edges) - 1)]
    lines += [f"{LOOK_NAMES[look]} looks, {rooms['flights']} rooms: their first views' median mean grey level "
              f"{np.median(rooms['first_view_mean']):.0f}, the same views' in the grey room "
              f"{np.median(rooms['grey_twin_mean']):.0f}.", "",
              "| model | all rooms | " + " | ".join(f"grey levels {q}" for q in quarters) + " |",
              "|---|---:|" + "---:|" * len(quarters)]
    for row in (r for r in rows.values() if r["look"] == look):
      lines.append(f"| {row['model']} | {100 * row['landed_on_platform']:.1f}% | "
                   + " | ".join(f"{100 * q['landed_on_platform']:.1f}% ({q['rooms']})" for q in row["quarters"])
                   + " |")
    bins = [f"blur {lo:g}-{hi:g} px" if hi else "no blur" for lo, hi in BLUR_BINS]
    lines += ["", "| model | " + " | ".join(bins) + " |", "|---|" + "---:|" * len(bins)]
    for row in (r for r in rows.values() if r["look"] == look):
      lines.append(f"| {row['model']} | " + " | ".join(
          f"{100 * b['landed_on_platform']:.1f}% / {100 * b['did_not_land']:.1f}% ({b['rooms']})" if b["rooms"] else "-"
          for b in row["blur"]) + " |")
    lines.append("")
  lines.append(end)
  return "\n".join(lines)


if __name__ == "__main__":
  main()
