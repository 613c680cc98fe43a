"""Which of a look's draws cost a pilot its landings: validation rooms under drawn looks, grouped by
each quantity the look draws (its lights, camera effects, mount jitter, textures and tints).

    python -m research.look_factors_study --look heldout --workers 2

Each model is a shipped one (a folder of tello_mj/models, flown as it is) or a row of
research/appearance_study.py (found in --out, or trained there as that study trains it). It
flies --flights validation rooms (seed 0, never the test rooms) under --look looks, the same rooms
for every model. Each room is drawn again from its flight record (brightness_study.room) and every
quantity of FACTORS is read from its look. A factor's rooms are then grouped: by the values it takes
(a count, a texture generator), or by quarters of its values over the rooms (the same edges for every
model), with its rooms that draw none apart (no blur, no compression, no obstacle); each group's
landings on the platform are counted. Since a look's draws are independent of the room's geometry
and of each other, a quantity that costs nothing lands as often in each of its groups, up to the
binomial spread of a group's rooms (about 3 points at 250 rooms and 80%). Each room's outcome,
quantities and redraws (with its flight index, what draws the room again) go to
research/measurements/look_factors.json (in git), so other groupings need no flight again; section
`look-factors` of docs/research/results.md is written from it (`--write-only`: from the file alone).

`--again` flies the rooms of the darkest quarter of floor tints that a model never landed in once
more, each saved as a scene and flown by `eval --scenes`: as drawn, from the same start turned to
face the platform, and with only the floor's tint made light grey (AGAIN). A pilot that lands
once it faces the platform had lost its way; one that lands once the floor is light could not see
its way on the dark one.
"""

import argparse
import dataclasses
import datetime
import math
import os
import pathlib
import platform
import sys
import tempfile

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

import numpy as np  # noqa: E402

from research import (
  appearance_study,  # noqa: E402
  brightness_study,  # noqa: E402
  docs,  # noqa: E402
  study_common,  # noqa: E402
)
from tello_mj.pipeline import evaluate  # noqa: E402
from tello_mj.sim import appearance, scene  # noqa: E402
from train_jax.policy import ModelPolicy  # noqa: E402

MEASUREMENTS = pathlib.Path(__file__).resolve().parent / "measurements" / "look_factors.json"
MODELS_DIR = pathlib.Path(__file__).resolve().parents[1] / "tello_mj" / "models"
VERSION = 1  # of the measurement file
SPLIT = "validation"
MODELS = ("tello-fisheye", "tello-fisheye-random")
LOOK_NAMES = {"random": "Random", "heldout": "Held-out"}
LUMA = np.array([0.299, 0.587, 0.114])  # the grey the camera makes of RGB (OpenCV's RGB2GRAY)
QUARTERS = 4
FLOOR = "floor's tint, grey"  # the factor the picture and `--again` follow
LIGHT_FLOOR = (0.85, 0.85, 0.85)  # the tint `--again` gives a dark floor: about the grey room's floor


def luma(rgb) -> float:
  return float(LUMA @ np.asarray(rgb))


def _generator(look: appearance.Appearance, surface: str) -> str | None:
  texture = look.surface(surface).texture
  return appearance.BANK[texture] if texture >= 0 else None


def _obstacle_contrast(params: scene.SceneParams) -> float | None:
  """The smallest difference of grey between an obstacle's tint (its shade times the obstacles'
  colour) and the walls' tint; None in a room without obstacles."""
  look = params.appearance
  walls, tint = luma(look.surface("walls").rgb), look.surface("obstacles").rgb
  return min((abs(luma(appearance.obstacle_rgb(tint, o.grey)) - walls) for o in params.obstacles), default=None)


# name -> (how its rooms are grouped, what it reads from a room): "values" groups by the values it
# takes, "quarters" by quarters of them; "quarters+none" keeps the rooms where it is 0 (drawn off) apart.
FACTORS = {
    "lights": ("values", lambda p: len(p.appearance.lights)),
    "light diffuse (sum)": ("quarters", lambda p: sum(light.diffuse for light in p.appearance.lights)),
    "ambient (sum)": ("quarters", lambda p: sum(light.ambient for light in p.appearance.lights)),
    "exposure": ("quarters", lambda p: p.appearance.effects.exposure),
    "gamma": ("quarters", lambda p: p.appearance.effects.gamma),
    "blur sigma (px)": ("quarters+none", lambda p: p.appearance.effects.blur),
    "noise sd (grey levels)": ("quarters", lambda p: p.appearance.effects.noise),
    "JPEG quality": ("quarters+none", lambda p: p.appearance.effects.jpeg_quality),
    "mount tilt, absolute (deg)": ("quarters", lambda p: abs(p.appearance.tilt_deg)),
    "mount field of view (deg)": ("quarters", lambda p: p.appearance.fov_deg),
    "walls' texture": ("values", lambda p: _generator(p.appearance, "walls")),
    "floor's texture": ("values", lambda p: _generator(p.appearance, "floor")),
    "obstacles' texture": ("values", lambda p: _generator(p.appearance, "obstacles") if p.obstacles else None),
    "floor's tint, grey": ("quarters", lambda p: luma(p.appearance.surface("floor").rgb)),
    "marker's tint, grey": ("quarters", lambda p: luma(p.appearance.surface("platform").rgb)),
    "obstacles against walls, grey": ("quarters", _obstacle_contrast),
    "floor less walls, grey": ("quarters", lambda p: luma(p.appearance.surface("floor").rgb)
                               - luma(p.appearance.surface("walls").rgb)),  # below 0: a floor darker than its walls
}


def factors(params: scene.SceneParams) -> dict:
  """Every FACTORS quantity of the room `params` (None where the room has none of it), rounded."""
  values = {}
  for name, (_, read) in FACTORS.items():
    value = read(params)
    values[name] = round(value, 4) if isinstance(value, float) else value  # (counts stay ints)
  return values


def with_every_factor(rooms: dict, look: str) -> dict:
  """The measured rooms of `look` with every FACTORS quantity: those a file written before a
  quantity was added lacks are read from the rooms drawn again (their redraws), with no flight."""
  missing = [name for name in FACTORS if name not in rooms["factors"]]
  if missing:
    config = evaluate.EvalConfig(flights=rooms["flights"], split=SPLIT, appearance=look)
    drawn = [factors(brightness_study.room(config, {"flight": k, "redraws": n}))
             for k, n in enumerate(rooms["redraws"])]
    rooms["factors"] |= {name: [d[name] for d in drawn] for name in missing}
  return rooms


def groups(kind: str, values: list, landed: list[bool]) -> list[dict]:
  """The groups of rooms of one factor (`kind` as in FACTORS; rooms whose value is None left out):
  each with its label, its room count and its share that landed on the platform. Quarters are
  closed below, the last one closed above too (a value on an inner edge counts in the upper one)."""
  known = [(v, ok) for v, ok in zip(values, landed) if v is not None]
  group = lambda label, hits: {"group": label, "rooms": len(hits),  # noqa: E731
                               "landed_on_platform": round(float(np.mean(hits)), 4)}
  if kind == "values":
    return [group(str(value), [ok for v, ok in known if v == value])
            for value in sorted({v for v, _ in known}, key=str)]
  out = []
  if kind == "quarters+none":
    off = [ok for v, ok in known if v == 0]
    out += [group("none", off)] if off else []
    known = [(v, ok) for v, ok in known if v != 0]
  v, ok = np.array([v for v, _ in known], float), np.array([ok for _, ok in known], bool)
  edges, which = quarters(v)
  return out + [group(f"{edges[q]:.3g} to {edges[q + 1]:.3g}", ok[which == q]) for q in range(QUARTERS)
                if (which == q).any()]


def quarters(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
  """The QUARTERS + 1 edges of `values`' quarters and each value's quarter (0: the lowest), closed
  below, the last one closed above too."""
  edges = np.quantile(values, np.linspace(0, 1, QUARTERS + 1))
  return edges, np.clip(np.searchsorted(edges, values, side="right") - 1, 0, QUARTERS - 1)


def spread(group_list: list[dict]) -> float:
  """The largest minus the smallest landed share over a factor's groups (points)."""
  shares = [g["landed_on_platform"] for g in group_list]
  return 100 * (max(shares) - min(shares))


PICTURE = "look_factors_floor.png"  # in docs/img
PICTURED = {("tello-fisheye-random", "heldout"): (180, 120, 40), ("tello-fisheye-random", "random"): (230, 190, 120),
            ("tello-fisheye", "heldout"): (40, 40, 200), ("tello-fisheye", "random"): (130, 130, 240)}  # BGR


def picture(study: dict, img: pathlib.Path = docs.IMG) -> pathlib.Path:
  """docs/img/look_factors_floor.png from the measurement file: landed on the platform by the
  floor's tint (each quarter at its rooms' median), for the shipped models measured, each look."""
  from tello_mj.pipeline import files, plots
  series = []
  for (model, look), colour in PICTURED.items():
    row = study["rows"].get(f"{model}/{look}")
    if row is None:
      continue
    tints = np.array(study["rooms"][look]["factors"][FLOOR], float)
    _, which = quarters(tints)
    landed = groups(FACTORS[FLOOR][0], list(tints), [o == "landed_on_platform" for o in row["outcomes"]])
    series.append((f"{model}, {LOOK_NAMES[look].lower()}",
                   [(float(np.median(tints[which == q])), 100 * g["landed_on_platform"]) for q, g in enumerate(landed)],
                   colour))
  path = img / PICTURE
  low = min(y for _, points, _ in series for _, y in points)
  files.write_png(path, plots.scatter(series, "landed on the platform by the floor's tint (validation rooms)",
                                      "floor's tint, grey (quarter's median)", "landed %", connect=True, y_max=100,
                                      y_min=10 * (low // 10), width=900))
  return path


def facing(params: scene.SceneParams) -> scene.SceneParams:
  """The room with the drone's start turned to face the platform (forward is (cos yaw, sin yaw))."""
  start, platform = params.start, params.platform
  return dataclasses.replace(params, start=scene.Pose2D(start.x, start.y, math.atan2(platform.y - start.y,
                                                                                      platform.x - start.x)))


def light_floor(params: scene.SceneParams) -> scene.SceneParams:
  """The room with its floor's tint LIGHT_FLOOR and every other draw of its look as it was."""
  look = params.appearance
  surfaces = tuple((name, dataclasses.replace(s, rgb=LIGHT_FLOOR) if name == "floor" else s)
                   for name, s in look.surfaces)
  return dataclasses.replace(params, appearance=dataclasses.replace(look, surfaces=surfaces))


AGAIN = {"as drawn": lambda params: params, "facing the platform": facing, "light floor": light_floor}


def lost_rooms(rooms: dict, row: dict) -> list[int]:
  """The rooms of the darkest quarter of floor tints that `row`'s model never landed in."""
  _, which = quarters(np.array(rooms["factors"][FLOOR], float))
  return [k for k, (q, outcome) in enumerate(zip(which, row["outcomes"])) if q == 0 and outcome == "did_not_land"]


def fly_again(config: evaluate.EvalConfig, rooms: dict, row: dict, policy, workers: int) -> dict:
  """`row`'s lost rooms (lost_rooms) flown again by `policy` in each way of AGAIN, each room saved as
  a scene (its look, start and platform) and flown by `eval --scenes`: the outcome counts of each."""
  lost, counts = lost_rooms(rooms, row), {}
  with tempfile.TemporaryDirectory() as tmp:
    for way, change in AGAIN.items():
      paths = []
      for k in lost:
        paths.append(pathlib.Path(tmp) / f"{len(paths)}.json")
        scene.save_scene(change(brightness_study.room(config, {"flight": k, "redraws": rooms["redraws"][k]})),
                         paths[-1])
      records = evaluate.run(dataclasses.replace(config, flights=len(paths), scenes=tuple(paths)), policy,
                             workers=workers) if paths else []
      counts[way] = {o: sum(r["outcome"] == o for r in records) for o in ("landed_on_platform", "did_not_land")}
  return {"rooms": len(lost), "ways": counts}


def check_models(names: list[str]) -> list[str]:
  """`names`, each a shipped model or an appearance-study row; SystemExit naming the first that is neither."""
  shipped = sorted(p.name for p in MODELS_DIR.iterdir() if (p / "model.json").exists())
  for name in names:
    if name not in shipped and name not in appearance_study.ORDER:
      raise SystemExit(f"unknown model {name!r}: one of {', '.join(shipped)} (tello_mj/models) or a row of "
                       "research/appearance_study.py")
  return names


def model_dir(args, name: str) -> pathlib.Path:
  """The folder of model `name` (check_models'): a shipped one, or an appearance-study row's
  (trained into args.out where no finished run is there)."""
  path = MODELS_DIR / name
  return path if (path / "model.json").exists() else appearance_study.trained(args, name)[0]


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--models", default=",".join(MODELS),
                      help="comma-separated folders of tello_mj/models or rows of research/appearance_study.py")
  parser.add_argument("--look", choices=("random", "heldout"), default="heldout")
  parser.add_argument("--flights", type=int, default=1000, help="validation rooms (default 1000)")
  parser.add_argument("--workers", type=int, default=2)
  parser.add_argument("--samples", type=int, default=appearance_study.SAMPLES, help="a row's samples")
  parser.add_argument("--epochs", type=int, default=8, help="as the appearance study (a row it must train)")
  parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/appearance"))
  parser.add_argument("--measurements", type=pathlib.Path, default=MEASUREMENTS)
  parser.add_argument("--write-only", action="store_true",
                      help="write docs/research/results.md from the measurement file")
  parser.add_argument("--again", action="store_true",
                      help="also fly the darkest-floor rooms each model never landed in again: as drawn, facing the "
                           "platform, and with a light floor (a row already measured is not flown again)")
  args = parser.parse_args()
  study = study_common.load(args.measurements, VERSION, {"rooms": {}, "rows": {}}, "measure its rows again")
  names = [] if args.write_only else check_models([n for n in args.models.split(",") if n])
  study["rooms"] = {look: with_every_factor(rooms, look) for look, rooms in study["rooms"].items()}
  study_common.save(args.measurements, study, indent=None)  # (with the quantities with_every_factor added)
  command = (f"python -m research.look_factors_study --models {args.models} --look {args.look} "
             f"--flights {args.flights} --workers {args.workers}" + (" --again" if args.again else ""))
  config = evaluate.EvalConfig(flights=args.flights, split=SPLIT, appearance=args.look)
  machine = {"measured": str(datetime.date.today()), "command": command,
             "machine": f"{platform.machine()}, {os.cpu_count()} cores"}
  for name in names:
    policy, key = ModelPolicy(model_dir(args, name), "fisheye"), f"{name}/{args.look}"
    if not (args.again and study["rows"].get(key, {}).get("flights") == args.flights):  # (--again: a row once)
      records = evaluate.run(config, policy, workers=args.workers,
                             progress=lambda done: print(f"\r{name}: {len(done)}/{args.flights} flights", end="",
                                                         file=sys.stderr, flush=True))
      print(file=sys.stderr)
      rooms = study["rooms"].get(args.look)
      if rooms is None or rooms["flights"] != args.flights:  # the rooms' quantities: once per look
        study["rows"] = {k: r for k, r in study["rows"].items() if r["look"] != args.look}  # (other rooms' rows)
        study["again"] = {k: a for k, a in study.get("again", {}).items() if k in study["rows"]}
        drawn = [factors(brightness_study.room(config, r)) for r in records]
        study["rooms"][args.look] = {"flights": args.flights, "redraws": [r["redraws"] for r in records],
                                     "factors": {f: [d[f] for d in drawn] for f in FACTORS}}
      outcomes = [r["outcome"] for r in records]
      study["rows"][key] = {"model": name, "look": args.look, "flights": args.flights, "outcomes": outcomes,
                            "landed_on_platform": round(float(np.mean([o == "landed_on_platform" for o in outcomes])),
                                                        4), **machine}
      study.get("again", {}).pop(key, None)  # (flown for the row this replaces)
      print(name, args.look, study["rows"][key]["landed_on_platform"], flush=True)
    if args.again:
      study.setdefault("again", {})[key] = {**fly_again(config, study["rooms"][args.look], study["rows"][key], policy,
                                                        args.workers), **machine}
      print(name, args.look, "again", study["again"][key]["ways"], flush=True)
    study_common.save(args.measurements, study, indent=None)  # (long columns: one line)
  picture(study)
  docs.write_section("look-factors", section(study), docs.RESULTS)


def section(study: dict) -> str:
  """Section `look-factors` of docs/research/results.md from the measurement file."""
  begin, end = docs.markers("look-factors")
  rows, again = study["rows"], study.get("again", {})
  lines = [begin, "## Which draws of a look cost a pilot its landings", "",
           study_common.measured_by([*rows.values(), *again.values()])
           + f". The {SPLIT} rooms (seed 0; never the test rooms) under drawn looks, the same rooms for every "
           "model, grouped by each quantity their looks draw: by its values, or by quarters of them over the rooms "
           "(`none`: the rooms that draw none of it, apart; the obstacles' rows leave out rooms without obstacles; "
           "grey: of a tint, 0.299 R + 0.587 G + 0.114 B). Landed on the platform in each group; `spread`: a "
           "model's best group less its worst, in points. A look's draws are independent of the room and of each "
           "other, so a quantity that costs nothing spreads only by chance: about 3 points for groups of 250 rooms "
           "at 80%, 4 for groups of 125. `tello-fisheye` is trained in the grey room, `tello-fisheye-random` on "
           "random looks; other models are rows of the appearance study (section \"Room looks\").", "",
           f"![landed on the platform by the floor's tint](../img/{PICTURE})", ""]
  for look, rooms in study["rooms"].items():
    models = [r for r in rows.values() if r["look"] == look]
    tables = []
    for row in models:
      landed = [o == "landed_on_platform" for o in row["outcomes"]]
      tables.append({name: groups(FACTORS[name][0], rooms["factors"][name], landed) for name in FACTORS})
    lines += [f"{LOOK_NAMES[look]} looks, {rooms['flights']} rooms; the columns' models and their landings on the "
              "platform: " + ", ".join(f"{k} `{r['model']}` {100 * r['landed_on_platform']:.1f}%"
                                       for k, r in enumerate(models, 1)) + ".", "",
              "| quantity | group (rooms) | " + " | ".join(str(k) for k in range(1, len(models) + 1)) + " |",
              "|---|---|" + "---:|" * len(models)]
    for name in FACTORS:
      lines.append(f"| {name} | spread | " + " | ".join(f"{spread(t[name]):.1f}" for t in tables) + " |")
      for k, g in enumerate(tables[0][name]):
        lines.append(f"| | {g['group']} ({g['rooms']}) | "
                     + " | ".join(f"{100 * t[name][k]['landed_on_platform']:.1f}%" for t in tables) + " |")
    lines.append("")
    for row, table in zip(models, tables):
      widest = sorted(table, key=lambda n: -spread(table[n]))[:3]
      lines.append(f"- `{row['model']}`, widest spreads: "
                   + "; ".join(f"{n} {spread(table[n]):.1f} points" for n in widest) + ".")
    lines.append("")
    flown = [(r, again[f"{r['model']}/{look}"]) for r in models if f"{r['model']}/{look}" in again]
    if flown:
      lines += [f"The rooms in the darkest quarter of floor tints that a model never landed in, flown again by it "
                f"(`--again`): as drawn, from the same start turned to face the platform, and with only the floor's "
                f"tint made light grey ({LIGHT_FLOOR[0]:g}); each room saved as a scene and flown by `eval --scenes`. "
                "Landed on the platform / never landed, of its rooms:", "",
                "| model | rooms | " + " | ".join(AGAIN) + " |", "|---|---:|" + "---:|" * len(AGAIN)]
      for row, a in flown:
        lines.append(f"| `{row['model']}` | {a['rooms']} | " + " | ".join(
            f"{a['ways'][w]['landed_on_platform']} / {a['ways'][w]['did_not_land']}" for w in AGAIN) + " |")
      lines.append("")
  lines.append(end)
  return "\n".join(lines)


if __name__ == "__main__":
  main()
