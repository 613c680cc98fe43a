"""Does memory help the pilot? The thesis network, the history baseline (more past commands and
frames) and the recurrent pilot trained by behaviour cloning on the same oracle flights, at equal
labelled samples, flown on validation rooms (for any choice) and on the test rooms (reported), split
by the room's optimal path length.

    python studies/memory_study.py --sizes 25000 --methods thesis,history-8,recurrent-64

Per size N: `collect --samples N` (collection seed 0; a larger size grows a copy of the smaller
file, so the sizes are nested), then per method `train --target set` (seed 0, the best epoch by
validation set accuracy) and `eval` on --val-flights validation rooms and --flights test rooms
(seed 0), each flight's record kept (records_validation.json, records_test.json). A rerun reuses
finished collections, trainings and evaluations; rows go to out/study.json. Writes section
`memory` of docs/results.md.
"""

import argparse
import datetime
import json
import os
import pathlib
import platform
import shutil
import sys

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tools"))  # docs.py
import docs  # noqa: E402
from tello_mj import actions  # noqa: E402
from tello_mj.pipeline import collect, evaluate, report  # noqa: E402
from train_jax import train  # noqa: E402
from train_jax.policy import ModelPolicy  # noqa: E402

METHODS = {  # name: train.TrainConfig settings (the -dagger ones: dagger.DaggerConfig's)
    "thesis": {"arch": "thesis", "batch": 32},
    "history-8": {"arch": "history", "history": 8, "frames": 1, "batch": 32},
    "history-8x3": {"arch": "history", "history": 8, "frames": 3, "batch": 32},
    "recurrent-64": {"arch": "recurrent", "hidden": 64, "batch": 8},
    "recurrent-64-noprev": {"arch": "recurrent", "hidden": 64, "batch": 8, "prev_commands": 0},
    "thesis-dagger": {"arch": "thesis"},
    "recurrent-64-dagger": {"arch": "recurrent", "hidden": 64},
    "recurrent-64-noprev-dagger": {"arch": "recurrent", "hidden": 64, "prev_commands": 0},
}
DAGGER_ROUNDS = 4  # round 0: half the samples from the oracle; then three rounds of a sixth each
BUCKETS = ((0, 20, "<= 20"), (21, 30, "21-30"), (31, 40, "31-40"), (41, 10_000, "> 40"))  # optimal commands


def _records(model_dir: pathlib.Path, flights: int, split: str, workers: int) -> list[dict]:
  path = model_dir / f"records_{split}.json"
  if path.exists():
    return json.loads(path.read_text())
  records = evaluate.run(evaluate.EvalConfig(flights=flights, split=split), ModelPolicy(model_dir, "fisheye"),
                         workers=workers)
  records = json.loads(json.dumps(records, default=float))
  path.write_text(json.dumps(records))
  return records


def by_length(records: list[dict]) -> list[dict]:
  """Landed on the platform and crashed per optimal-path bucket (BUCKETS)."""
  out = []
  for lo, hi, name in BUCKETS:
    group = [r for r in records if lo <= r["bfs_length"] <= hi]
    share = (lambda o: sum(r["outcome"] == o for r in group) / len(group)) if group else (lambda o: None)
    out.append({"bucket": name, "flights": len(group), "landed_on_platform": share("landed_on_platform"),
                "crashed": share("crashed")})
  return out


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
  parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/memory"))
  parser.add_argument("--no-write", action="store_true", help="do not write docs/results.md")
  parser.add_argument("--write-only", action="store_true", help="write docs/results.md from out/study.json")
  args = parser.parse_args()
  args.out.mkdir(parents=True, exist_ok=True)
  study = args.out / "study.json"
  rows = json.loads(study.read_text())["rows"] if study.exists() else {}
  for size in [] if args.write_only else [int(s) for s in args.sizes.split(",")]:
    data = dataset(args.out, size, args.workers)
    for method in args.methods.split(","):
      name = f"{method}@{size}"
      model = args.out / name.replace("@", "-")
      if method.endswith("-dagger"):
        model, seconds = dagger_run(model, size, args.epochs, args.flights, args.workers, **METHODS[method])
      elif not (model / "metrics.json").exists():
        config = train.TrainConfig(epochs=args.epochs, patience=args.epochs, target="set", **METHODS[method])
        train.fit(config, data, model, resume=(model / "checkpoint.npz").exists())
      history = json.loads((model / "history.json").read_text())
      if not method.endswith("-dagger"):
        seconds = sum(h["seconds"] for h in history)
      metrics = json.loads((model / "metrics.json").read_text())
      val = _records(model, args.val_flights, "validation", args.workers)
      test = _records(model, args.flights, "test", args.workers)
      rows[name] = {"method": method, "samples": size, "settings": METHODS[method],
                    "test_metrics": {k: metrics[k] for k in ("accuracy", "macro_f1", "set_accuracy")},
                    "train_seconds": seconds, "epochs": len(history), "model": str(model),
                    "validation": report.summarize(val, {})["outcomes"],
                    "test": report.summarize(test, {})["outcomes"], "test_by_length": by_length(test),
                    "command": command(args)}
      study.write_text(json.dumps({"rows": rows}, indent=1))
      print(name, json.dumps(rows[name]["validation"]), json.dumps(rows[name]["test"]), flush=True)
  if not args.no_write:
    write(args, rows)


def dagger_run(run_dir: pathlib.Path, samples: int, epochs: int, flights: int, workers: int,
               **settings) -> tuple[pathlib.Path, float]:
  """`dagger` with `samples` labelled samples in DAGGER_ROUNDS rounds (target set, `epochs` a round,
  min(100, `flights`) test flights a round for its curve; nothing is chosen by them), with
  dagger.DaggerConfig `settings`: the last round's model and the seconds all rounds spent
  training. studies/appearance_study.py runs its DAgger models through it too."""
  from tello_mj.pipeline import dagger
  per_round = samples // 2 // (DAGGER_ROUNDS - 1)
  config = dagger.DaggerConfig(rounds=DAGGER_ROUNDS, samples_per_round=per_round,
                               first_round_samples=samples - per_round * (DAGGER_ROUNDS - 1), epochs=epochs,
                               patience=epochs, eval_flights=min(100, flights), **settings)
  state = dagger.run(config, run_dir, train.dagger_learner(), workers=workers)
  timing = json.loads((run_dir / "dagger_timing.json").read_text())
  return run_dir / f"round_{state['rounds'][-1]['round']}", sum(r["train_s"] for r in timing)


def command(args) -> str:
  return (f"python studies/memory_study.py --sizes {args.sizes} --methods {args.methods} --epochs {args.epochs} "
          f"--val-flights {args.val_flights} --flights {args.flights} --workers {args.workers}")


def _pct(v) -> str:
  return "-" if v is None else f"{100 * v:.1f}%"


def write(args, rows: dict) -> None:
  begin, end = docs.markers("memory")
  order = sorted(rows, key=lambda k: (rows[k]["samples"], list(METHODS).index(rows[k]["method"])))
  commands = sorted({rows[k]["command"] for k in order})
  lines = [begin, "## Memory: thesis network, history baseline, recurrent pilot", "",
           f"{datetime.date.today()}, {', '.join(f'`{c}`' for c in commands)} on {platform.machine()}, "
           f"{os.cpu_count()} cores (CPU only). Behaviour cloning on oracle flights (collection seed 0; "
           "the sizes are nested), target `set`, the best epoch by validation set accuracy; flown on "
           f"{args.val_flights} validation rooms and on the {args.flights} test rooms (seed 0). "
           "`history-K` sees the last K commands, `history-KxF` also F stacked frames; "
           "`recurrent-H` is the GRU pilot with H state units, trained on whole flights (`-noprev`: without the "
           "previous commands in its input); `-dagger`: DAgger in 4 rounds, half the samples from the oracle "
           "in round 0, the last round's model.", "",
           "| method | samples | validation: landed / crashed | test: landed on platform | crashed | "
           "landed outside | did not land | test set accuracy | epochs | training hours |",
           "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
  for k in order:
    r = rows[k]
    v, o = r["validation"], r["test"]
    lines.append(f"| {r['method']} | {r['samples']:,} | {_pct(v['landed_on_platform'])} / {_pct(v['crashed'])} | "
                 f"{_pct(o['landed_on_platform'])} | {_pct(o['crashed'])} | {_pct(o['landed_outside'])} | "
                 f"{_pct(o['did_not_land'])} | {_pct(r['test_metrics']['set_accuracy'])} | {r['epochs']} | "
                 f"{r['train_seconds'] / 3600:.2f} |")
  lines += ["", "Test flights landed on the platform (and crashed) by the room's optimal path length:", "",
            "| method | samples | " + " | ".join(f"{name} commands" for _, _, name in BUCKETS) + " |",
            "|---|---:|" + "---:|" * len(BUCKETS)]
  for k in order:
    r = rows[k]
    cells = [f"{_pct(b['landed_on_platform'])} ({_pct(b['crashed'])}), n={b['flights']}" for b in r["test_by_length"]]
    lines.append(f"| {r['method']} | {r['samples']:,} | " + " | ".join(cells) + " |")
  records = {k: json.loads((pathlib.Path(rows[k]["model"]) / "records_test.json").read_text()) for k in order}
  seen = in_view(args.out, records[order[0]])
  lines += ["", "Test flights by whether the platform is in view at takeoff (any pixel of it in the image "
            "when the drone hovers at its start): landed on the platform (crashed):", "",
            "| method | samples | in view | not in view |", "|---|---:|---:|---:|"]
  for k in order:
    v = by_view(records[k], seen)
    lines.append(f"| {rows[k]['method']} | {rows[k]['samples']:,} | " + " | ".join(
        f"{_pct(v[n]['landed_on_platform'])} ({_pct(v[n]['crashed'])}), n={v[n]['flights']}"
        for n in ("in view", "not in view")) + " |")
  lines += ["", "Turning on past the goal's heading (a run of more than 18 turns one way, 180 deg, which no "
            "optimal path has) and what followed it, test flights:", "",
            "| method | samples | flights with such a run | of them crashed | of them landed on platform | "
            "crashes after such a run |", "|---|---:|---:|---:|---:|---:|"]
  for k in order:
    flown = [r for r in records[k] if r["outcome"] != "unreachable"]
    over = [r for r in flown if overturn(r["actions"])]
    crashed = [r for r in flown if r["outcome"] == "crashed"]
    share = lambda group, o: _pct(sum(r["outcome"] == o for r in group) / len(group)) if group else "-"  # noqa: E731
    lines.append(f"| {rows[k]['method']} | {rows[k]['samples']:,} | {_pct(len(over) / len(flown))} | "
                 f"{share(over, 'crashed')} | {share(over, 'landed_on_platform')} | "
                 f"{_pct(sum(overturn(r['actions']) for r in crashed) / len(crashed)) if crashed else '-'} |")
  lines += ["", pictures(args.out, rows, order, records), end]
  docs.write_section("memory", "\n".join(lines), docs.RESULTS)


COLOURS = {"thesis": (60, 60, 200), "history-8": (40, 160, 230), "history-8x3": (160, 120, 40),
           "recurrent-64": (60, 160, 60), "recurrent-64-noprev": (120, 200, 120), "thesis-dagger": (150, 60, 150),
           "recurrent-64-dagger": (30, 90, 30), "recurrent-64-noprev-dagger": (0, 200, 0)}  # BGR


def pictures(out: pathlib.Path, rows: dict, order: list, records: dict) -> str:
  """docs/img/memory_by_length.png (landed by optimal path length, each method at its largest
  size) and docs/img/memory_recurrent_maps.png (the recurrent pilot's flights in test rooms where
  the thesis network did not land on the platform, same size); the markdown that shows them."""
  from tello_mj.pipeline import files, plots
  from tello_mj.pipeline.evaluate import RoomConfig
  img = docs.RESULTS.parent / "img"
  largest = {}
  for k in order:
    largest[rows[k]["method"]] = k
  centres = {"<= 20": 15, "21-30": 25, "31-40": 35, "> 40": 45}
  series = [(f"{rows[k]['method']} {rows[k]['samples'] // 1000}k",
             [(centres[b["bucket"]], 100 * b["landed_on_platform"]) for b in rows[k]["test_by_length"]
              if b["landed_on_platform"] is not None], COLOURS[rows[k]["method"]]) for k in largest.values()]
  files.write_png(img / "memory_by_length.png", plots.scatter(
      series, "landed on the platform by optimal path length (test flights)",
      "optimal path (commands, bucket centre)", "landed %", connect=True, y_max=100,
      width=max(640, 170 * len(series))))  # room for the legend's row
  text = "![landed by optimal path length](img/memory_by_length.png)"
  recurrent = sorted((k for k in largest.values() if rows[k]["method"].startswith("recurrent")),  # best on validation
                     key=lambda k: -rows[k]["validation"]["landed_on_platform"])
  thesis = {rows[k]["samples"]: k for k in order if rows[k]["method"] == "thesis"}
  if recurrent and rows[recurrent[0]]["samples"] in thesis:
    k = recurrent[0]
    failed = {r["flight"] for r in records[thesis[rows[k]["samples"]]] if r["outcome"] != "landed_on_platform"}
    chosen = [r for r in records[k] if r["flight"] in failed]
    files.write_png(img / "memory_recurrent_maps.png", report.trajectory_grid(chosen, RoomConfig(), per_outcome=4))
    landed = sum(r["outcome"] == "landed_on_platform" for r in chosen)
    text += (f"\n\nThe recurrent pilot with the most validation landings ({rows[k]['method']}, {rows[k]['samples']:,} "
             f"samples) in the {len(failed)} test rooms where the "
             f"thesis network did not land on the platform: it lands in {landed} of them. Up to four flights "
             "of each outcome, top down:\n\n![recurrent flights where the thesis network fails]"
             "(img/memory_recurrent_maps.png)")
  return text


if __name__ == "__main__":
  main()
