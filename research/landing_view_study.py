"""What do room looks take from a pilot without memory? The platform at the oracle's landing, and
the per-step accuracy of pilots trained in the grey room or on random looks, under each look.

    python -m research.landing_view_study --rooms 500 --samples 3000 --train-samples 10000 --epochs 4

Part 1, the landing view: test rooms 0..--rooms-1 (seed 0; a room has the same geometry under
every look), the drone flown along the oracle's path to the state where the oracle lands, and the
platform's pixels in the camera there (tello_mj.sim.rig.Rig.platform_pixels), under the default,
random and held-out looks, and under random looks with the camera-mount jitter (tilt, field of
view) set to zero.
Part 2, per step: tello-fisheye-thesis (shipped beside the default model), and the thesis network
by behaviour cloning (target set, seed 0, the best of --epochs by validation set accuracy) on
--train-samples oracle samples of default or of random looks (collection seed 0), and on the
default looks with `train --augment` (photometric augmentation, train_jax.augment), scored on
--samples oracle samples of each look (collection seed 100, the same rooms under each look): set
accuracy and the F1 of `land`. `recurrent-random`: the recurrent pilot on the random looks'
samples; `recurrent-random-wide`: the same with a wider image encoder (`train --filters
16,32,32,32`), whether the encoder's capacity limits what random looks teach.
Figures go to research/measurements/landing_view.json (in git); section `landing-view` of
docs/research/results.md is written from it. A rerun reuses collections and trainings (--out). `--models`
measures only the named per-step rows and adds them to the measurement file (the landing views
and other rows stay as they were measured; a row measured so names its own date and command).
"""

import argparse
import dataclasses
import datetime
import itertools
import json
import os
import pathlib
import platform

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

from research import (
  docs,  # noqa: E402
  study_common,  # noqa: E402
)
from tello_mj import actions  # noqa: E402
from tello_mj.models import THESIS_MODEL  # noqa: E402
from tello_mj.pipeline import collect, evaluate, flight  # noqa: E402
from tello_mj.pipeline.dataset import Dataset  # noqa: E402
from tello_mj.sim.rig import Rig  # noqa: E402
from train_jax import checkpoint, train  # noqa: E402

LOOKS = ("default", "random", "heldout")
VIEWS = (*LOOKS, "random, no jitter")
FEW_PIXELS = 20
SPLITS = ("train", "val", "test")
VERSION = 1  # of the measurement file
THESIS = study_common.THESIS  # the per-step row of the thesis network shipped beside the default
WIDE = (16, 32, 32, 32)  # `recurrent-random-wide`'s encoder filters (the thesis: 8, 16, 8, 32)
MODELS = {  # per-step rows: (training look, train --augment, arch, encoder filters); THESIS as shipped
    "bc-default": ("default", False, "thesis", None), "bc-random": ("random", False, "thesis", None),
    "bc-default-augment": ("default", True, "thesis", None),
    "recurrent-random": ("random", False, "recurrent", None),
    "recurrent-random-wide": ("random", False, "recurrent", WIDE)}
MEASUREMENTS = pathlib.Path(__file__).resolve().parent / "measurements" / "landing_view.json"


def without_jitter(params):
  look = dataclasses.replace(params.appearance, tilt_deg=0.0, fov_deg=0.0)
  return dataclasses.replace(params, appearance=look)


def landing_pixels(rooms: int, view: str) -> list[int]:
  """Platform pixels at the oracle's landing state in test rooms 0..rooms-1 under `view`."""
  look = view.split(",")[0]
  config = evaluate.EvalConfig(flights=rooms)
  pixels = []
  with Rig(config.room, config.drone, config.camera) as rig:
    for k in range(rooms):
      params, path, _ = flight.solvable_scene(flight.evaluation_rng(0, k), rig, f"test room {k}", appearance=look)
      if view != look:
        params = without_jitter(params)
        rig.load(params)
      if path[-1] != actions.LAND:
        raise RuntimeError(f"the oracle's path in test room {k} does not end by landing")
      for command in path[:-1]:
        rig.drone.execute(command)
      pixels.append(rig.platform_pixels())
  return pixels


def view_row(pixels: list[int]) -> dict:
  p = np.asarray(pixels)
  return {"rooms": len(p), "none": float(np.mean(p == 0)), "few": float(np.mean(p < FEW_PIXELS)),
          "median": float(np.median(p))}


def per_step(model_dir: pathlib.Path, data_path: pathlib.Path) -> dict:
  """Set accuracy and per-class F1 of a model on every sample of a dataset (a recurrent one steps
  through each flight from its start, as it flies)."""
  params, card = checkpoint.load_model(model_dir)
  with Dataset(data_path) as data:
    if card.get("kind") == "recurrent":
      from train_jax import sequences
      flights = [f for split in SPLITS for f in sequences.FlightBatches.read(data, split, 8).flights]
      s = sequences.evaluate(params, sequences.FlightBatches(flights, 8))
    else:
      s = train.evaluate_rows(params, itertools.chain(*(data.batches(split, 256) for split in SPLITS)))
  return {"set_accuracy": s["set_accuracy"], "f1": {k: v["f1"] for k, v in s["per_class"].items()},
          "samples": int(sum(v["support"] for v in s["per_class"].values()))}


def trained(args, name: str) -> pathlib.Path:
  """Per-step row `name` of MODELS, trained on --train-samples oracle samples of its look."""
  look, augment, arch, filters = MODELS[name]
  data, run = args.out / f"train-{look}.h5", args.out / name
  collect.run(collect.CollectConfig(samples=args.train_samples, appearance=look), data, workers=args.workers)
  config = train.TrainConfig(epochs=args.epochs, patience=args.epochs, target="set", augment=augment, arch=arch,
                             batch=8 if arch == "recurrent" else 32, **({"filters": filters} if filters else {}))
  study_common.train_once(config, data, run)
  return run


def command(args) -> str:
  return (f"python -m research.landing_view_study --rooms {args.rooms} --samples {args.samples} "
          f"--train-samples {args.train_samples} --epochs {args.epochs} --workers {args.workers}"
          + (f" --models {args.models}" if args.models else ""))


def test_sets(args) -> dict[str, pathlib.Path]:
  """--samples oracle samples of each look to score on (collection seed 100, the same rooms)."""
  tests = {look: args.out / f"test-{look}.h5" for look in LOOKS}
  for look, path in tests.items():
    collect.run(collect.CollectConfig(samples=args.samples, appearance=look, seed=100), path, workers=args.workers)
  return tests


def scored(args, name: str, tests: dict) -> dict:
  """Per-step row `name` (THESIS as shipped, the others trained here) scored on each look's `tests`."""
  model_dir = THESIS_MODEL if name == THESIS else trained(args, name)
  row = {look: per_step(model_dir, tests[look]) for look in LOOKS}
  print(name, json.dumps(row), flush=True)
  return row


def measure_rows(args, study: dict) -> dict:
  """`study` (the measurement file) with --models' per-step rows measured again and added."""
  if (args.train_samples, args.epochs) != (study["train_samples"], study["epochs"]):
    raise SystemExit(f"--models adds rows to a study of {study['train_samples']:,} samples and {study['epochs']} "
                     "epochs: use those, or measure the whole study again (without --models)")
  names, tests = args.models.split(","), test_sets(args)
  added = {"measured": str(datetime.date.today()), "command": command(args)}
  for name in names:
    study["per_step"][name] = scored(args, name, tests)
    study.setdefault("added", {})[name] = added
  return study


def measure(args) -> dict:
  cache = args.out / f"views-{args.rooms}.json"
  views = json.loads(cache.read_text()) if cache.exists() else {}
  for view in VIEWS:
    if view not in views:
      views[view] = view_row(landing_pixels(args.rooms, view))
      cache.write_text(json.dumps(views))
    print(view, views[view], flush=True)
  tests = test_sets(args)
  steps = {name: scored(args, name, tests) for name in (THESIS, *MODELS)}
  return {"version": VERSION, "measured": str(datetime.date.today()), "command": command(args),
          "machine": f"{platform.machine()}, {os.cpu_count()} cores", "train_samples": args.train_samples,
          "epochs": args.epochs, "views": views, "per_step": steps}


def load(path: pathlib.Path) -> dict:
  study = study_common.load(path, VERSION, None, "measure again (run without --write-only)")
  study["per_step"] = study_common.legacy_named(study["per_step"])
  return study


def section(study: dict) -> str:
  begin, end = docs.markers("landing-view")
  v, s = study["views"], study["per_step"]
  pct = lambda x: f"{100 * x:.1f}%"  # noqa: E731
  lines = [begin, "## Room looks: what they take from a pilot without memory", "",
           f"{study['measured']}, `{study['command']}` on {study['machine']} (CPU only)."
           + "".join(f" Per-step rows {', '.join(f'`{n}`' for n in names)} measured (again) on {date} by `{cmd}`."
                     for (date, cmd), names in later_runs(study).items()), "",
           f"The platform in the camera at the oracle's landing state ({v['default']['rooms']} test rooms, seed "
           "0, the same rooms under each look; the mount jitter tilts the camera by up to 5 deg and widens or "
           "narrows it by up to 3 deg):", "",
           f"| look | platform out of view | fewer than {FEW_PIXELS} of its pixels | median pixels |",
           "|---|---:|---:|---:|"]
  lines += [f"| {view} | {pct(v[view]['none'])} | {pct(v[view]['few'])} | {v[view]['median']:.0f} |" for view in VIEWS]
  lines += ["", "Per step, on oracle samples of each look (collection seed 100; set accuracy / F1 of `land`): "
            f"`{THESIS}` is the thesis network shipped beside the default model (default looks); `bc-default` and "
            "`bc-random` the thesis network "
            f"by behaviour cloning on {study['train_samples']:,} samples of default or random looks "
            f"({study['epochs']} epochs)" + ("; `bc-default-augment` the same on default looks with `train "
                                           "--augment` (another exposure, gamma, black and white level and "
                                           "sensor noise drawn for every training image)" if
                                           "bc-default-augment" in s else "")
            + ("; `recurrent-random` the recurrent pilot (`--arch recurrent`, hidden size 64) on the random "
               "looks' samples, scored stepping through each flight from its start" if "recurrent-random" in s
               else "")
            + ("; `recurrent-random-wide` the same with a wider image encoder (filters "
               f"{', '.join(map(str, WIDE))} for the thesis's 8, 16, 8, 32)" if "recurrent-random-wide" in s
               else "") + ".", "",
            "| model | " + " | ".join(LOOKS) + " |", "|---|" + "---:|" * len(LOOKS)]
  for name, row in s.items():
    lines.append(f"| {name} | " + " | ".join(f"{pct(row[look]['set_accuracy'])} / {row[look]['f1']['land']:.2f}"
                                             for look in LOOKS) + " |")
  plain, rand = s["bc-default"], s["bc-random"]
  acc = lambda row, look: row[look]["set_accuracy"]  # noqa: E731
  spread = max(acc(rand, look) for look in LOOKS) - min(acc(rand, look) for look in LOOKS)
  drop = acc(plain, "default") - acc(plain, "heldout")
  worst = max(plain["default"]["f1"], key=lambda c: plain["default"]["f1"][c] - rand["default"]["f1"][c])
  lines += ["",
            f"- Per step, `bc-default` falls from {pct(acc(plain, 'default'))} in grey rooms to "
            f"{pct(acc(plain, 'heldout'))} under held-out looks (`{THESIS}`: "
            f"{pct(acc(s[THESIS], 'default'))} to {pct(acc(s[THESIS], 'heldout'))}); `bc-random` spans "
            f"{100 * spread:.1f} points across the three looks"
            + (", so random looks in training carry its per-step accuracy to looks it never saw, "
               f"for {100 * (acc(plain, 'default') - acc(rand, 'default')):.1f} points less in grey rooms."
               if spread < drop / 2 else "."),
            f"- In grey rooms random looks cost `{worst}` the most: F1 {rand['default']['f1'][worst]:.2f} for "
            f"`bc-random` against {plain['default']['f1'][worst]:.2f} for `bc-default`"
            + ("." if worst == "land" else f" (`land`: {rand['default']['f1']['land']:.2f} against "
               f"{plain['default']['f1']['land']:.2f}).") +
            " At the landing state the platform lies at the bottom edge of the image; the "
            f"mount jitter puts it out of view in {pct(v['random']['none'])} of the rooms under random looks "
            f"({pct(v['random, no jitter']['none'])} without the jitter, {pct(v['default']['none'])} in the grey "
            "room). From one image such a state looks like one short of the platform.",
            *augmented(s, acc), *remembered(s, acc), *widened(s, acc), end]
  return "\n".join(lines)


def later_runs(study: dict) -> dict:
  """{(date, command): [row, ...]} of the per-step rows measured by a later `--models` run."""
  runs = {}
  for name, run in study.get("added", {}).items():
    runs.setdefault((run["measured"], run["command"]), []).append(name)
  return runs


def augmented(s: dict, acc) -> list[str]:
  """The bullet on `train --augment`, where it was measured."""
  if "bc-default-augment" not in s:
    return []
  plain, aug, rand = s["bc-default"], s["bc-default-augment"], s["bc-random"]
  pct = lambda x: f"{100 * x:.1f}%"  # noqa: E731
  return [f"- `train --augment` on the grey rooms' samples: {pct(acc(aug, 'heldout'))} under held-out looks "
          f"against {pct(acc(plain, 'heldout'))} without it and {pct(acc(rand, 'heldout'))} for `bc-random`, "
          f"{pct(acc(aug, 'default'))} in grey rooms against {pct(acc(plain, 'default'))}: augmenting the "
          f"images already collected buys {'part' if acc(aug, 'heldout') < acc(rand, 'heldout') else 'all'} of "
          "what rendering random looks buys there, at no rendering cost."
          if acc(aug, "heldout") > acc(plain, "heldout") else
          f"- `train --augment` on the grey rooms' samples: {pct(acc(aug, 'heldout'))} under held-out looks "
          f"against {pct(acc(plain, 'heldout'))} without it: no gain."]


def remembered(s: dict, acc) -> list[str]:
  """The bullet on the recurrent pilot, where it was measured."""
  if "recurrent-random" not in s:
    return []
  rec, rand = s["recurrent-random"], s["bc-random"]
  land = lambda row: " / ".join(f"{row[look]['f1']['land']:.2f}" for look in LOOKS)  # noqa: E731
  better = all(rec[look]["f1"]["land"] > rand[look]["f1"]["land"] for look in LOOKS)
  return [f"- With memory: `recurrent-random`'s `land` F1 is {land(rec)} (default / random / held-out) against "
          f"{land(rand)} for `bc-random` on the same samples, its set accuracy "
          f"{' / '.join(f'{100 * acc(rec, look):.1f}%' for look in LOOKS)} against "
          f"{' / '.join(f'{100 * acc(rand, look):.1f}%' for look in LOOKS)}: "
          + ("remembering the approach gives back part of the landings the image hides." if better else
             "at this budget its memory does not give back the landings the image hides.")]


def widened(s: dict, acc) -> list[str]:
  """The bullet on the wider encoder, where it was measured."""
  if not {"recurrent-random", "recurrent-random-wide"} <= s.keys():
    return []
  rec, wide = s["recurrent-random"], s["recurrent-random-wide"]
  gain, grey = (acc(wide, look) - acc(rec, look) for look in ("heldout", "default"))
  accs = lambda row: " / ".join(f"{100 * acc(row, look):.1f}%" for look in LOOKS)  # noqa: E731
  land = lambda row: " / ".join(f"{row[look]['f1']['land']:.2f}" for look in LOOKS)  # noqa: E731
  return [f"- A wider encoder (`recurrent-random-wide`): set accuracy {accs(wide)} (default / random / held-out) "
          f"against {accs(rec)}, `land` F1 {land(wide)} against {land(rec)}: "
          + (f"{100 * gain:.1f} points more under held-out looks ({100 * grey:.1f} in grey rooms), so at this budget "
             "the encoder's capacity is part of what limits what random looks teach." if gain >= 0.01 else
             "within a point under held-out looks, so at this budget the encoder's capacity is not what limits "
             "what random looks teach.")]


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--rooms", type=int, default=500)
  parser.add_argument("--samples", type=int, default=3000, help="oracle samples per look to score on")
  parser.add_argument("--train-samples", type=int, default=10_000)
  parser.add_argument("--epochs", type=int, default=4)
  parser.add_argument("--workers", type=int, default=2)
  parser.add_argument("--models", default="",
                      help=f"comma-separated per-step rows to measure and add, of {', '.join((THESIS, *MODELS))} "
                      "(default: the whole study)")
  parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/landing-view"))
  parser.add_argument("--measurements", type=pathlib.Path, default=MEASUREMENTS)
  parser.add_argument("--write-only", action="store_true",
                      help="write docs/research/results.md from the measurement file")
  args = parser.parse_args()
  unknown = [n for n in args.models.split(",") if n and n not in (THESIS, *MODELS)]
  if unknown:
    raise SystemExit(f"unknown model {unknown[0]!r}: one of {', '.join((THESIS, *MODELS))}")
  if not args.write_only:
    args.out.mkdir(parents=True, exist_ok=True)
    study = measure_rows(args, load(args.measurements)) if args.models else measure(args)
    study_common.save(args.measurements, study)
  docs.write_section("landing-view", section(load(args.measurements)), docs.RESULTS)


if __name__ == "__main__":
  main()
