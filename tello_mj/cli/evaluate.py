"""`tello-mj eval`: closed-loop evaluation flights and their report."""

import argparse
import pathlib

from tello_mj.cli.common import (
  CliError,
  add_appearance,
  add_batch_flights,
  add_workers_options,
  executor,
  load_policy,
  policy_options,
  positive_int,
  writable_dir,
)
from tello_mj.sim import gl


def add(commands) -> None:
  ev = commands.add_parser("eval", help="closed-loop test flights and a report with pictures",
                           description="Flies --flights test flights (flight k in scene k of --seed), "
                           "or one flight in each --scenes room, and writes report.json, report.md, "
                           "flights.csv, flights.json and PNGs.")
  ev.add_argument("--flights", type=positive_int, default=None, help="test flights (default 1000)")
  ev.add_argument("--scenes", type=pathlib.Path, nargs="+", default=None, metavar="FILE",
                  help="fly these rooms instead (scene.json files or gen-scene directories), one flight "
                  "each; a room without a path to the platform is reported as unreachable"),
  policy_options(ev)
  ev.add_argument("--split", choices=("test", "validation"), default="test",
                  help="test rooms (default; the numbers to report) or validation rooms (to choose a "
                  "model or a setting without looking at the test flights)")
  add_workers_options(ev)
  add_batch_flights(ev)
  ev.add_argument("--out", type=pathlib.Path, default=pathlib.Path("reports/eval"),
                  help="report directory (default reports/eval)")
  add_appearance(ev, "the random rooms (not --scenes files, which carry their own)")
  ev.set_defaults(run=_eval)


def _scenes(args: argparse.Namespace):
  """(the --scenes files as strings, their common RoomConfig), or ((), None) without --scenes."""
  if args.scenes is None:
    return (), None
  if args.flights is not None:
    raise CliError("give --flights or --scenes, not both (--scenes flies each room once)")
  from tello_mj.sim import scene
  files, rooms = [], set()
  for given in args.scenes:
    path = given / "scene.json" if given.is_dir() else given
    if not path.is_file():
      raise CliError(f"--scenes {given}: no such scene file (a scene.json or a gen-scene directory)")
    try:
      rooms.add(scene.load_scene(path).room)
    except (ValueError, KeyError, TypeError) as e:
      raise CliError(f"--scenes {path}: not a usable scene file ({e})") from None
    files.append(str(path))
  if len(rooms) > 1:
    raise CliError("--scenes: the rooms differ in size or settings; evaluate them in separate runs")
  return tuple(files), rooms.pop()


def _eval(args: argparse.Namespace) -> None:
  gl.choose_backend()  # before anything imports MuJoCo
  runner = executor(args)
  scenes, room = _scenes(args)
  from tello_mj.pipeline import progress
  flights = len(scenes) if scenes else (args.flights or 1000)
  bar = progress.Progress(flights, "eval", unit="flights")
  bar.note("loading the policy" if args.policy == "model" else "starting")
  policy, camera, name = load_policy(args)
  out = writable_dir(args.out)  # after the checks: a bad input leaves no folder behind
  from tello_mj.pipeline import evaluate, files, report
  config = evaluate.EvalConfig(flights=flights, seed=args.seed, camera=camera, split=args.split,
                               scenes=scenes, appearance=args.appearance,
                               **({"room": room} if room is not None else {}))
  bar.note(f"flying (the first {'flights compile' if args.policy == 'model' else 'rooms are drawn'})")

  def show(records):
    n = len(records)
    share = {o: sum(r["outcome"] == o for r in records) / n for o in evaluate.OUTCOMES}
    bar.update(n, f"landed on platform {100 * share['landed_on_platform']:.1f}%  crashed "
               f"{100 * share['crashed']:.1f}%")

  records = evaluate.run(config, policy, workers=args.workers, progress=show, executor=runner,
                         batch_flights=args.batch_flights)
  bar.close()
  seconds = {k: sum(r["seconds"][k] for r in records) for k in records[0]["seconds"]}
  timing = {"wall_s": bar.seconds, "workers": args.workers, "batch_flights": args.batch_flights,
            "executor": args.executor, "stage_s": seconds}
  files.write_json(out / "timing.json", timing)
  meta = {"policy": name, "seed": args.seed, "camera": camera.preset, "config": config.to_dict()}
  rep = report.write(records, meta, out, config.room, split=args.split)
  split = "" if args.split == "test" else f" ({args.split} rooms)"
  where = " on Ray" if args.executor == "ray" else ""
  print(f"{flights:,} flights in {bar.seconds:.1f} s ({args.workers} worker{'s' if args.workers > 1 else ''}"
        f"{where}); policy {name}, seed {args.seed}{split}")
  for o in evaluate.OUTCOMES:
    print(f"  {o.replace('_', ' '):20s} {rep['counts'][o]:6,}  {100 * rep['outcomes'][o]:5.1f}%")
  total = sum(seconds.values()) or 1.0
  print("time per stage (summed over workers): " +
        ", ".join(f"{k} {v:.1f} s ({100 * v / total:.0f}%)" for k, v in seconds.items()))
  print(f"report: {out / 'report.md'} (+ report.json, flights.csv, flights.json, *.png)")
