"""Does memory help the pilot? The thesis network, the history baseline (more past commands and
frames) and the recurrent pilot trained by behaviour cloning on the same oracle flights, at equal
labelled samples, flown on validation rooms (for any choice) and on the test rooms (reported), split
by the room's optimal path length.

    python -m research.memory_study --sizes 25000 --methods thesis,history-8,recurrent-64

Per size N: `collect --samples N` (collection seed 0; a larger size grows a copy of the smaller
file, so the sizes are nested), then per method `train --target set` (seed 0, the best epoch by
validation set accuracy) and `eval` on --val-flights validation rooms and --flights test rooms
(seed 0), each flight's record kept (records_validation.json, records_test.json). A rerun reuses
finished collections, trainings and evaluations. Each row's numbers (every figure the tables print)
go to the measurement file research/measurements/memory.json, kept in git, so later runs add rows
to the tables without the models and records of earlier ones; section `memory` of docs/research/results.md
is written from it. Method `tello-fisheye-thesis` flies tello_mj/models/tello-fisheye-thesis (the
thesis network by DAgger, the default model until recurrent-64-search-dagger at 25,000 samples took
its place) as it is, once per run (its row is named by its card's samples; --sizes does not apply).
"""

import argparse
import dataclasses
import datetime
import json
import math
import os
import pathlib
import platform
import shutil

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

from research import (
  docs,  # noqa: E402
  study_common,  # noqa: E402
)
from tello_mj import actions  # noqa: E402
from tello_mj.pipeline import collect, evaluate, report  # noqa: E402
from train_jax import train  # noqa: E402

METHODS = {  # name: train.TrainConfig settings (the -dagger ones: dagger.DaggerConfig's)
    study_common.THESIS: {},  # tello_mj/models/tello-fisheye-thesis as it is (not trained here; its card's samples)
    "thesis": {"arch": "thesis", "batch": 32},
    "history-8": {"arch": "history", "history": 8, "frames": 1, "batch": 32},
    "history-8x3": {"arch": "history", "history": 8, "frames": 3, "batch": 32},
    "recurrent-64": {"arch": "recurrent", "hidden": 64, "batch": 8},
    "recurrent-64-noprev": {"arch": "recurrent", "hidden": 64, "batch": 8, "prev_commands": 0},
    "recurrent-128-noprev": {"arch": "recurrent", "hidden": 128, "batch": 8, "prev_commands": 0},
    "thesis-dagger": {"arch": "thesis"},
    "recurrent-64-dagger": {"arch": "recurrent", "hidden": 64},
    "recurrent-64-noprev-dagger": {"arch": "recurrent", "hidden": 64, "prev_commands": 0},
    "recurrent-64-search-dagger": {"arch": "recurrent", "hidden": 64, "oracle": "searching"},
}
DAGGER = ("thesis-dagger", "recurrent-64-dagger", "recurrent-64-noprev-dagger", "recurrent-64-search-dagger")  # by
# DAgger (dagger_run, their settings dagger.DaggerConfig's); the others by collect and train
DAGGER_ROUNDS = 4  # round 0: half the samples from the oracle; then three rounds of a sixth each
BUCKETS = report.LENGTH_BUCKETS  # optimal path lengths (commands)
ROOT = pathlib.Path(__file__).resolve().parents[1]
MODELS = pathlib.Path("tello_mj") / "models"  # (from ROOT)
THESIS = study_common.THESIS
THESIS_SHIPPED, SHIPPED = MODELS / THESIS, MODELS / "tello-fisheye"
LEGACY = {"shipped": THESIS}  # method names of rows measured before the recurrent pilot shipped
MEASUREMENTS = pathlib.Path(__file__).resolve().parent / "measurements" / "memory.json"
VERSION = 1  # of the measurement file


def load(path: pathlib.Path) -> dict:
  """The measurement file ({"version", "runs", "rows", "maps"}), or an empty one where there is none."""
  study = study_common.load(path, VERSION, {"runs": [], "rows": {}, "maps": None},
                             "measure its rows again into a new file (--measurements)")
  for row in study["rows"].values():
    if row["method"] in LEGACY:
      row.update(method=LEGACY[row["method"]], model=str(THESIS_SHIPPED))
  study["rows"] = {f"{row['method']}@{row['samples']}": row for row in study["rows"].values()}
  for run in study["runs"]:
    for old, new in LEGACY.items():
      run["command"] = run["command"].replace(f"--methods {old} ", f"--methods {new} ")
  return study


save = study_common.save


def by_length(records: list[dict]) -> list[dict]:
  """Landed on the platform and crashed per optimal-path bucket (BUCKETS); unreachable rooms (no
  optimal path) in none."""
  return [{"bucket": name, **_landed_crashed([r for r in records if r["bfs_length"] is not None
                                               and lo <= r["bfs_length"] <= hi])} for lo, hi, name in BUCKETS]


def empty_rooms(records: list[dict]) -> dict:
  """Landed on the platform and crashed in the rooms without obstacles (the target: all landed)."""
  return _landed_crashed([r for r in records if r["n_obstacles"] == 0])


def _landed_crashed(group: list[dict]) -> dict:
  """The group's flights and its shares landed on the platform and crashed (None for no flights)."""
  share = lambda o: sum(r["outcome"] == o for r in group) / len(group) if group else None  # noqa: E731
  return {"flights": len(group), "landed_on_platform": share("landed_on_platform"), "crashed": share("crashed")}


def in_view(out: pathlib.Path, records: list[dict]) -> dict[int, bool]:
  """Whether the camera sees the platform (any pixel, tello_mj.sim.rig.Rig.platform_pixels) when
  the drone hovers at its start after takeoff, per test flight; out/in_view_test.json caches it
  (the rooms and starts are the same for every method)."""
  path = out / "in_view_test.json"
  seen = {int(k): v for k, v in json.loads(path.read_text()).items()} if path.exists() else {}
  missing = [r for r in records if r["flight"] not in seen and r["outcome"] != "unreachable"]
  if missing:
    from tello_mj.sim.rig import Rig
    config = evaluate.EvalConfig(flights=len(records))
    with Rig(config.room, config.drone, config.camera) as rig:
      for r in missing:
        rig.load(report.scene_of(r, config.room, "test"))
        rig.drone.execute(actions.TAKEOFF)
        seen[r["flight"]] = rig.platform_pixels() > 0
    path.write_text(json.dumps({str(k): v for k, v in sorted(seen.items())}))
  return seen


def overturn(commands: list[int], limit: int = 18) -> bool:
  """Whether a flight turned more than `limit` times in a row one way (more than 180 deg)."""
  run, last = 0, None
  for c in commands:
    run = run + 1 if c == last and c in (actions.CW, actions.CCW) else 1
    last = c
    if c in (actions.CW, actions.CCW) and run > limit:
      return True
  return False


def by_view(records: list[dict], seen: dict[int, bool]) -> dict:
  """Landed on the platform and crashed, split by whether the platform is in view at takeoff."""
  out = {}
  for name, want in (("in view", True), ("not in view", False)):
    group = [r for r in records if r["outcome"] != "unreachable" and seen[r["flight"]] == want]
    out[name] = {"flights": len(group),
                 "landed_on_platform": sum(r["outcome"] == "landed_on_platform" for r in group) / max(len(group), 1),
                 "crashed": sum(r["outcome"] == "crashed" for r in group) / max(len(group), 1)}
  return out


def dataset(out: pathlib.Path, samples: int, workers: int) -> pathlib.Path:
  """out/data{N}.h5 with N samples (seed 0); grown from the largest smaller one when there is one."""
  path = out / f"data{samples}.h5"
  if not path.exists():
    smaller = sorted((int(p.stem[4:]), p) for p in out.glob("data*.h5") if p.stem[4:].isdigit()
                     and int(p.stem[4:]) < samples)
    growing = out / f"data{samples}.partial.h5"
    if smaller and not growing.exists():
      shutil.copyfile(smaller[-1][1], growing)
    collect.run(collect.CollectConfig(samples=samples), growing, workers=workers)
    growing.rename(path)
  return path


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--sizes", default="25000", help="comma-separated labelled sample budgets")
  parser.add_argument("--methods", default=",".join(METHODS), help=f"comma-separated, of {', '.join(METHODS)}")
  parser.add_argument("--epochs", type=int, default=8)
  parser.add_argument("--val-flights", type=int, default=500)
  parser.add_argument("--flights", type=int, default=1000)
  parser.add_argument("--workers", type=int, default=2)
  parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/memory"),
                      help="datasets, models and flight records")
  parser.add_argument("--measurements", type=pathlib.Path, default=MEASUREMENTS)
  parser.add_argument("--no-write", action="store_true", help="do not write docs/research/results.md")
  parser.add_argument("--write-only", action="store_true",
                      help="write docs/research/results.md from the measurement file")
  args = parser.parse_args()
  args.out.mkdir(parents=True, exist_ok=True)
  study = load(args.measurements)
  methods = args.methods.split(",")
  unknown = [m for m in methods if m not in METHODS]
  if unknown:
    raise SystemExit(f"unknown method(s) {', '.join(unknown)}: of {', '.join(METHODS)}")
  sizes = [] if args.write_only else [int(s) for s in args.sizes.split(",")]
  jobs = [(m, size) for size in sizes for m in methods if m != THESIS]
  if THESIS in methods and not args.write_only:
    jobs.insert(0, (THESIS, None))  # once, whatever the sizes
  for method, size in jobs:
    data = dataset(args.out, size, args.workers) if size and method not in DAGGER else None
    row = measure(args, data, method, size)
    name = f"{method}@{row['samples']}"
    study["rows"][name] = row
    run = {"date": str(datetime.date.today()), "command": command(args), "machine": machine()}
    if run not in study["runs"]:
      study["runs"].append(run)
    save(args.measurements, study)
    print(name, json.dumps(row["validation"]), json.dumps(row["test"]), flush=True)
  if not args.no_write:
    study["maps"] = maps(study) or study["maps"]
    save(args.measurements, study)
    docs.write_section("memory", section(study, pictures(study)), docs.RESULTS)


def machine() -> str:
  return f"{platform.machine()}, {os.cpu_count()} cores (CPU only)"


def measure(args, data: pathlib.Path | None, method: str, size: int | None) -> dict:
  """Train (or reuse) `method` at `size` samples on `data`, fly it (or reuse its records) and
  summarise (`tello-fisheye-thesis`: that shipped model, at the samples it was trained on; no data or size)."""
  model, into, seconds = args.out / f"{method}-{size}", None, None
  if method == THESIS:
    model, into = ROOT / THESIS_SHIPPED, args.out / method
    into.mkdir(parents=True, exist_ok=True)
    size = study_common.card_samples(model)
  elif method in DAGGER:
    model, seconds = dagger_run(model, size, args.epochs, args.flights, args.workers, **METHODS[method])
  else:
    config = train.TrainConfig(epochs=args.epochs, patience=args.epochs, target="set", **METHODS[method])
    seconds = study_common.train_once(config, data, model)
  history = json.loads((model / "history.json").read_text())
  metrics = json.loads((model / "metrics.json").read_text())
  val = study_common.flight_records(model, args.val_flights, "validation", args.workers, into)
  test = study_common.flight_records(model, args.flights, "test", args.workers, into)
  return {"method": method, "samples": size, "date": str(datetime.date.today()), "settings": METHODS[method],
          "test_metrics": {k: metrics[k] for k in ("accuracy", "macro_f1", "set_accuracy")},
          "train_seconds": seconds, "epochs": len(history),
          "model": str(THESIS_SHIPPED if method == THESIS else model),
          "flights": {"validation": len(val), "test": len(test)},
          "validation": report.summarize(val, {})["outcomes"], "test": report.summarize(test, {})["outcomes"],
          "test_by_length": by_length(test), "test_empty": empty_rooms(test),
          "test_by_view": by_view(test, in_view(args.out, test)),
          "overturn": overturns(test)}


def overturns(records: list[dict]) -> dict:
  """Flights that turned past the goal's heading (`overturn`), of them crashed and landed on the
  platform, the share of crashes that followed such a run, and the crashes' median distance from
  the platform (m)."""
  flown = [r for r in records if r["outcome"] != "unreachable"]
  over = [r for r in flown if overturn(r["actions"])]
  crashed = [r for r in flown if r["outcome"] == "crashed"]
  share = lambda group, o: sum(r["outcome"] == o for r in group) / len(group) if group else None  # noqa: E731
  return {"share": len(over) / len(flown), "crashed": share(over, "crashed"),
          "landed_on_platform": share(over, "landed_on_platform"),
          "crashes_after": sum(overturn(r["actions"]) for r in crashed) / len(crashed) if crashed else None,
          "crash_distance": float(np.median([r["end_distance"] for r in crashed])) if crashed else None}


def dagger_run(run_dir: pathlib.Path, samples: int, epochs: int, flights: int, workers: int,
               rounds: int = DAGGER_ROUNDS, **settings) -> tuple[pathlib.Path, float]:
  """`dagger` with `samples` labelled samples in `rounds` rounds, half of them round 0's (all of
  them where `rounds` is 1; target set, `epochs` a round, min(100, `flights`) test flights a round
  for its curve; nothing is chosen by them), with `settings` (fields of dagger.DaggerConfig, or of its
  `train`): the last round's
  model and the seconds all rounds spent training. research/appearance_study.py runs its DAgger
  models through it too."""
  from tello_mj.pipeline import dagger
  per_round = samples // 2 // (rounds - 1) if rounds > 1 else samples
  train_fields = {f.name for f in dataclasses.fields(train.TrainConfig)}
  training = dagger.training(epochs=epochs, patience=epochs, **{k: v for k, v in settings.items() if k in train_fields})
  config = dagger.DaggerConfig(rounds=rounds, samples_per_round=per_round,
                               first_round_samples=samples - per_round * (rounds - 1), eval_flights=min(100, flights),
                               train=training, **{k: v for k, v in settings.items() if k not in train_fields})
  state = dagger.run(config, run_dir, train.dagger_learner(), workers=workers)
  timing = json.loads((run_dir / "dagger_timing.json").read_text())
  return run_dir / f"round_{state['rounds'][-1]['round']}", sum(r["train_s"] for r in timing)


def command(args) -> str:
  return (f"python -m research.memory_study --sizes {args.sizes} --methods {args.methods} --epochs {args.epochs} "
          f"--val-flights {args.val_flights} --flights {args.flights} --workers {args.workers}")


def _pct(v) -> str:
  return "-" if v is None else f"{100 * v:.1f}%"


def _metres(v) -> str:
  return "-" if v is None else f"{v:.2f} m"


def _hours(seconds) -> str:
  return "-" if seconds is None else f"{seconds / 3600:.2f}"


def shipping(rows: dict, card: dict) -> str:
  """Which model the validation rooms choose: the most landings on the platform, then the fewest
  crashes (the test flights choose nothing); and whether it is the one shipped as tello-fisheye (the
  row whose test-split metrics are `card`'s, its metrics.json)."""
  rank = lambda k: (rows[k]["validation"]["landed_on_platform"], -rows[k]["validation"]["crashed"])  # noqa: E731
  v = lambda k: f"{_pct(rows[k]['validation']['landed_on_platform'])} / {_pct(rows[k]['validation']['crashed'])}"  # noqa: E731
  name = lambda k: f"{rows[k]['method']} at {rows[k]['samples']:,} samples"  # noqa: E731
  shipped = next((k for k in rows if all(rows[k]["test_metrics"][m] == card[m] for m in rows[k]["test_metrics"])),
                 None)
  if shipped is None:
    raise SystemExit(f"no row of the study is the model in {SHIPPED} (its metrics.json matches none)")
  best = max(rows, key=rank)
  head = "Shipping, by the validation rooms alone (landed / crashed): "
  if best == shipped:
    thesis = next(k for k in rows if rows[k]["method"] == THESIS)
    return (f"{head}{name(best)} ({v(best)}) lands most often: it is the shipped model, {SHIPPED} "
            f"(the thesis network shipped beside it, {THESIS_SHIPPED}: {v(thesis)}).")
  return (f"{head}{name(best)} ({v(best)}) lands more often than the shipped model, {name(shipped)} "
          f"({v(shipped)}): it is the one to ship.")


def order(rows: dict) -> list[str]:
  return sorted(rows, key=lambda k: (rows[k]["samples"], list(METHODS).index(rows[k]["method"])))


def section(study: dict, picture_text: str) -> str:
  """Section `memory` of docs/research/results.md from the measurement file alone."""
  begin, end = docs.markers("memory")
  rows = study["rows"]
  keys = order(rows)
  runs = "; ".join(f"{r['date']}: `{r['command']}`" for r in study["runs"])
  flights = lambda split: " or ".join(  # noqa: E731
      str(n) for n in sorted({rows[k]["flights"][split] for k in keys}))
  lines = [begin, "## Memory: thesis network, history baseline, recurrent pilot", "",
           f"On {study['runs'][-1]['machine']}, by {runs}. Written from `research/measurements/memory.json` "
           "(the 2026-12-14 rows restored from the tables they wrote, to the 0.1% printed; those were "
           "labelled before the staged labeller, docs/decisions.md). Behaviour cloning on oracle flights "
           "(collection seed 0; the sizes are nested within a run), target `set`, the best epoch by "
           f"validation set accuracy; flown on {flights('validation')} validation rooms and on the "
           f"{flights('test')} test rooms (seed 0). "
           "`history-K` sees the last K commands, `history-KxF` also F stacked frames; "
           "`recurrent-H` is the GRU pilot with H state units, trained on whole flights (`-noprev`: without the "
           "previous commands in its input); `-dagger`: DAgger in 4 rounds, half the samples from the oracle "
           "in round 0, the last round's model (`-search-dagger`: the searching oracle, which knows only what "
           "the flight's camera has shown, labels and flies instead of the optimal-path one; section "
           "`search`); `tello-fisheye-thesis`: tello_mj/models/tello-fisheye-thesis as shipped (the "
           "thesis network by DAgger, the default model until 2026-12-20; its card's samples, its set accuracy "
           "on its own dataset's test split).",
           "", "| method | samples | measured | validation: landed / crashed | test: landed on platform | crashed | "
           "landed outside | did not land | test set accuracy | epochs | training hours |",
           "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
  for k in keys:
    r = rows[k]
    v, o = r["validation"], r["test"]
    lines.append(f"| {r['method']} | {r['samples']:,} | {r['date']} | {_pct(v['landed_on_platform'])} / "
                 f"{_pct(v['crashed'])} | {_pct(o['landed_on_platform'])} | {_pct(o['crashed'])} | "
                 f"{_pct(o['landed_outside'])} | {_pct(o['did_not_land'])} | "
                 f"{_pct(r['test_metrics'].get('set_accuracy'))} | {r['epochs']} | {_hours(r['train_seconds'])}"
                 f"{study_common.shared_mark(r)} |")
  lines += study_common.shared_note(rows[k] for k in keys)
  if any(rows[k]["method"] == THESIS for k in keys):
    lines += ["", shipping(rows, json.loads((ROOT / SHIPPED / "metrics.json").read_text()))]
  lines += ["", "Test flights landed on the platform (and crashed) by the room's optimal path length, and in "
            "the rooms without obstacles (rows measured before that column: -):", "",
            "| method | samples | " + " | ".join(f"{name} commands" for _, _, name in BUCKETS) + " | empty rooms |",
            "|---|---:|" + "---:|" * (len(BUCKETS) + 1)]
  for k in keys:
    groups = rows[k]["test_by_length"] + [rows[k].get("test_empty")]
    cells = ["-" if b is None else f"{_pct(b['landed_on_platform'])} ({_pct(b['crashed'])}), n={b['flights']}"
             for b in groups]
    lines.append(f"| {rows[k]['method']} | {rows[k]['samples']:,} | " + " | ".join(cells) + " |")
  lines += ["", "Test flights by whether the platform is in view at takeoff (any pixel of it in the image "
            "when the drone hovers at its start): landed on the platform (crashed):", "",
            "| method | samples | in view | not in view |", "|---|---:|---:|---:|"]
  for k in keys:
    v = rows[k]["test_by_view"]
    lines.append(f"| {rows[k]['method']} | {rows[k]['samples']:,} | " + " | ".join(
        f"{_pct(v[n]['landed_on_platform'])} ({_pct(v[n]['crashed'])}), n={v[n]['flights']}"
        for n in ("in view", "not in view")) + " |")
  lines += ["", "Turning on past the goal's heading (a run of more than 18 turns one way, 180 deg, which no "
            "optimal path has) and what followed it, test flights:", "",
            "| method | samples | flights with such a run | of them crashed | of them landed on platform | "
            "crashes after such a run | crashes' median distance from the platform |",
            "|---|---:|---:|---:|---:|---:|---:|"]
  for k in keys:
    o = rows[k]["overturn"]
    lines.append(f"| {rows[k]['method']} | {rows[k]['samples']:,} | {_pct(o['share'])} | {_pct(o['crashed'])} | "
                 f"{_pct(o['landed_on_platform'])} | {_pct(o['crashes_after'])} | {_metres(o.get('crash_distance'))} |")
  lines += ["", picture_text, end]
  return "\n".join(lines)


COLOURS = {"thesis": (60, 60, 200), "history-8": (40, 160, 230), "history-8x3": (160, 120, 40),
           "recurrent-64": (60, 160, 60), "recurrent-64-noprev": (120, 200, 120),
           "recurrent-128-noprev": (90, 140, 200), "thesis-dagger": (150, 60, 150),
           "recurrent-64-dagger": (30, 90, 30), "recurrent-64-noprev-dagger": (0, 200, 0),
           "recurrent-64-search-dagger": (0, 140, 255), THESIS: (0, 0, 0)}  # BGR


def _largest(rows: dict) -> dict[str, str]:
  """Each method's row at its largest size."""
  largest = {}
  for k in order(rows):
    largest[rows[k]["method"]] = k
  return largest


def pictures(study: dict, img: pathlib.Path = docs.IMG) -> str:
  """docs/img/memory_by_samples.png (test landings by labelled samples, per method) and
  docs/img/memory_by_length.png (landed by optimal path length, each method at its largest size)
  from the measurement file; the markdown that shows them and the maps `maps` drew."""
  from tello_mj.pipeline import files, plots
  rows = study["rows"]
  centres = {"<= 20": 15, "21-30": 25, "31-40": 35, "> 40": 45}
  series = [(f"{rows[k]['method']} {rows[k]['samples'] // 1000}k",
             [(centres[b["bucket"]], 100 * b["landed_on_platform"]) for b in rows[k]["test_by_length"]
              if b["landed_on_platform"] is not None], COLOURS[rows[k]["method"]]) for k in _largest(rows).values()]
  files.write_png(img / "memory_by_length.png", plots.scatter(
      series, "landed on the platform by optimal path length (test flights)",
      "optimal path (commands, bucket centre)", "landed %", connect=True, y_max=100,
      width=max(640, 170 * len(series))))  # room for the legend's row
  curves = {}
  for k in order(rows):
    point = (rows[k]["samples"] / 1000, 100 * rows[k]["test"]["landed_on_platform"])
    curves.setdefault(rows[k]["method"], []).append(point)
  floor = 10 * math.floor(min(y for p in curves.values() for _, y in p) / 10)  # the band the rows differ in
  files.write_png(img / "memory_by_samples.png", plots.scatter(
      [(m, p, COLOURS[m]) for m, p in curves.items()], "landed on the platform by labelled samples (test flights)",
      "labelled samples (thousands)", "landed %", connect=True, y_max=100, y_min=floor,
      width=max(640, 170 * len(curves))))
  return picture_text(study)


def picture_text(study: dict) -> str:
  text = ("![landed by labelled samples](../img/memory_by_samples.png)\n\n"
          "![landed by optimal path length](../img/memory_by_length.png)")
  m = study["maps"]
  if m:
    r = study["rows"][m["row"]]
    thesis = study["rows"][m.get("thesis_row", f"thesis@{r['samples']}")]["method"]  # (maps of 2026-12-18: thesis)
    text += (f"\n\nThe recurrent pilot with the most validation landings, each method at its largest size, "
             "of those whose flight records and the thesis network's were on the machine that drew this "
             f"({r['method']}, {r['samples']:,} samples), in the {m['thesis_failed']} test rooms where the thesis "
             f"network trained the same way at the same size ({thesis}) did not land on the platform: it lands in "
             f"{m['landed']} of them. Up to four flights of each outcome, top down:\n\n"
             "![recurrent flights where the thesis network fails](../img/memory_recurrent_maps.png)")
  return text + ("\n\nWhere these pilots fail, by whether a turn at the start shows the platform: the next section, "
                 "\"Memory: where the platform is out of view\" (`research/search_study.py`).")


def maps(study: dict, img: pathlib.Path = docs.IMG) -> dict | None:
  """docs/img/memory_recurrent_maps.png: the flights of the recurrent row with the most validation
  landings (each method at its largest size) in the test rooms where the thesis network trained
  the same way (thesis-dagger for a DAgger row, thesis otherwise) at the same size did not land on
  the platform, of the rows where both rows' flight records are on this machine (their models'
  folders); what it shows (for `picture_text`), or None."""
  from tello_mj.pipeline import files
  from tello_mj.pipeline.evaluate import RoomConfig
  rows = study["rows"]
  recurrent = sorted((k for k in _largest(rows).values() if METHODS[rows[k]["method"]].get("arch") == "recurrent"),
                     key=lambda k: -rows[k]["validation"]["landed_on_platform"])
  if not recurrent:
    return None
  for k in recurrent:
    thesis = f"thesis{'-dagger' if rows[k]['method'] in DAGGER else ''}@{rows[k]['samples']}"
    paths = [pathlib.Path(rows[j]["model"]) / "records_test.json" for j in (k, thesis)
             if j in rows and "model" in rows[j]]
    if len(paths) == 2 and all(p.exists() for p in paths):
      break
  else:
    return None
  records, thesis_records = (json.loads(p.read_text()) for p in paths)
  failed = {r["flight"] for r in thesis_records if r["outcome"] != "landed_on_platform"}
  chosen = [r for r in records if r["flight"] in failed]
  files.write_png(img / "memory_recurrent_maps.png", report.trajectory_grid(chosen, RoomConfig(), per_outcome=4))
  return {"row": k, "thesis_row": thesis, "thesis_failed": len(failed),
          "landed": sum(r["outcome"] == "landed_on_platform" for r in chosen), "date": str(datetime.date.today())}


if __name__ == "__main__":
  main()
