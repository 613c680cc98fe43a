"""Where is the platform while the pilot cannot see it? What the test rooms ask a pilot to find and
remember, and whether the pilots with and without memory fail where the platform is out of view.

    python -m research.search_study --rooms 1000 --pilots thesis-dagger@100000,recurrent-64-dagger@100000

Part 1, the rooms: test rooms 0..--rooms-1 (seed 0, the rooms `eval` flies), the drone hovering at
its start after takeoff, turned in place 10 deg at a time either way: the fewest turns after which
the camera shows the platform (tello_mj.sim.rig.Rig.platform_pixels > 0), or none of the 36
headings shows it; and the oracle's optimal path flown command by command: how many of its
commands are flown before the platform first shows.
Part 2, the pilots: rows of the memory study (research/measurements/memory.json) whose test flight
records are on this machine, `tello-fisheye-thesis` (the thesis network shipped beside the default
model), and `searching-oracle` (tello_mj.pipeline.searching, flown
here once), each flight replayed pose by pose (its record's trajectory): whether the platform ever
showed, and its outcome and commands by the room's kind from part 1.
Figures go to research/measurements/search.json (in git); section `search` of docs/research/results.md is
written from it.
"""

import argparse
import datetime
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
from tello_mj.pipeline import evaluate, flight, report  # noqa: E402
from tello_mj.pipeline.searching import SearchingOracle  # noqa: E402
from tello_mj.sim.rig import Rig  # noqa: E402

HEADINGS = round(360 / actions.TURN_DEG)  # headings of a turn in place, one command apart
KINDS = (("in view at takeoff", 0, 0), ("up to 90 deg of turning away", 1, HEADINGS // 4),
         ("90-180 deg of turning away", HEADINGS // 4 + 1, HEADINGS // 2), ("hidden from the start", None, None))
TARGET = 0.97  # landed on the platform, the memory pilot's target
VERSION = 2  # of the measurement file (2: each pilot's flight lengths)
MEASUREMENTS = pathlib.Path(__file__).resolve().parent / "measurements" / "search.json"
MEMORY = MEASUREMENTS.with_name("memory.json")
MAPS = docs.IMG / "search_hidden_rooms.png"
SEARCHER = "searching-oracle"  # the pilot key of the oracle that knows only what its camera showed
THESIS = study_common.THESIS  # the pilot key of the thesis network shipped beside the default (flown here)
SHIPPED_ROW = "recurrent-64-search-dagger@25000"  # the memory study's row of tello_mj/models/tello-fisheye


def turns_to_see(rig: Rig) -> int | None:
  """The fewest turns in place (either way) after which the camera shows the platform, the drone
  hovering where it is now; None where no heading shows it. Leaves the drone as it found it."""
  position, yaw = rig.drone.position.copy(), rig.drone.yaw
  try:
    for turns in range(HEADINGS // 2 + 1):
      for way in ((1,) if turns in (0, HEADINGS // 2) else (1, -1)):
        rig.drone.teleport(position, yaw + way * turns * actions.TURN_RAD)
        if rig.platform_pixels() > 0:
          return turns
    return None
  finally:
    rig.drone.teleport(position, yaw)


def rooms(count: int) -> dict:
  """Part 1 for test rooms 0..count-1, as columns: optimal path length, turns to see the platform
  from the start (None: hidden), the oracle's commands flown before it shows (None: never)."""
  config = evaluate.EvalConfig(flights=count)
  columns = {"bfs_length": [], "turns": [], "oracle_blind": []}
  with Rig(config.room, config.drone, config.camera) as rig:
    for k in range(count):
      _, path, _ = flight.solvable_scene(flight.evaluation_rng(0, k), rig, f"test room {k}")
      rig.drone.execute(path[0])  # takeoff
      columns["bfs_length"].append(len(path))
      columns["turns"].append(turns_to_see(rig))
      blind, seen = 0, rig.platform_pixels() > 0
      while not seen and blind < len(path) - 1:
        blind += 1
        rig.drone.execute(path[blind])
        seen = rig.platform_pixels() > 0
      columns["oracle_blind"].append(blind if seen else None)
      if k % 100 == 99:
        print(f"rooms: {k + 1}/{count}", flush=True)
  return columns


def replay(records: list[dict]) -> dict:
  """Part 2 for one pilot's test flights, as columns: outcome, commands flown, and the command
  after which the platform first showed (0: at takeoff; None: never)."""
  config = evaluate.EvalConfig(flights=len(records))
  columns = {"outcome": [], "length": [], "first_seen": []}
  with Rig(config.room, config.drone, config.camera) as rig:
    for r in sorted(records, key=lambda r: r["flight"]):
      rig.load(report.scene_of(r, config.room, "test"))
      first = None
      for step, (x, y, z, yaw) in enumerate(r["trajectory"][1:]):
        rig.drone.teleport((x, y, z), yaw)
        if rig.platform_pixels() > 0:
          first = step
          break
      columns["outcome"].append(r["outcome"])
      columns["length"].append(r["flight_length"])
      columns["first_seen"].append(first)
  return columns


def pilot_records(key: str, out: pathlib.Path, flights: int, workers: int) -> list[dict]:
  """The test flight records of the memory study's row `key` (method@samples), or of `THESIS`
  (that shipped model, flown here on `flights` test rooms once and kept in `out`)."""
  if key == THESIS:
    return study_common.flight_records(THESIS_MODEL, flights, "test", workers, out / THESIS)
  if key == SEARCHER:
    return searcher_records(flights, workers, out / SEARCHER / "records_test.json")
  rows = json.loads(MEMORY.read_text())["rows"]
  if key not in rows:
    raise SystemExit(f"{key}: no such row in {MEMORY} (rows: {', '.join(sorted(rows))}), nor `{THESIS}`")
  path = pathlib.Path(rows[key].get("model", "")) / "records_test.json"
  if not path.is_file():
    raise SystemExit(f"{key}: its test flight records ({path}) are not on this machine; run its memory study row")
  return json.loads(path.read_text())


def searcher_records(flights: int, workers: int, path: pathlib.Path) -> list[dict]:
  """The searching oracle's (tello_mj.pipeline.searching) flights in test rooms 0..flights-1, kept in
  `path` and read from there when present."""
  shown = lambda done: len(done) % 100 == 0 and print(f"{SEARCHER}: {len(done)}/{flights}", flush=True)  # noqa: E731
  return study_common.kept_records(path, SearchingOracle, flights, "test", workers, progress=shown)


def measure(args) -> dict:
  cache = args.out / f"rooms-{args.rooms}.json"
  if not cache.exists():
    cache.write_text(json.dumps(rooms(args.rooms)))
  room_columns = json.loads(cache.read_text())
  pilots, drawn = {}, None
  if args.maps not in args.pilots.split(","):
    raise SystemExit(f"--maps {args.maps}: not one of --pilots")
  for key in args.pilots.split(","):
    records = [r for r in pilot_records(key, args.out, args.rooms, args.workers) if r["flight"] < args.rooms]
    if len(records) != args.rooms:
      raise SystemExit(f"{key}: {len(records)} test flights, fewer than --rooms {args.rooms}")
    moved = sum(r["bfs_length"] != room_columns["bfs_length"][r["flight"]] for r in records
                if r["outcome"] != "unreachable")
    if moved:
      print(f"{key}: {moved} flights' optimal path lengths differ from today's oracle's", flush=True)
    pilots[key] = replay(records)
    print(key, "replayed", flush=True)
    if key == args.maps:
      drawn = draw_hidden(records, room_columns["turns"], key, args.doc.parent / "img" / MAPS.name)
  command = (f"python -m research.search_study --rooms {args.rooms} --pilots {args.pilots} --maps {args.maps} "
             f"--workers {args.workers}")
  return {"version": VERSION, "measured": str(datetime.date.today()), "command": command,
          "machine": f"{platform.machine()}, {os.cpu_count()} cores", "rooms": room_columns,
          "pilots": pilots, "maps": drawn}


def draw_hidden(records: list[dict], turns: list, key: str, path: pathlib.Path = MAPS) -> dict:
  """`path`: top-down maps of up to four of `key`'s flights of each outcome in the rooms that hide
  the platform from the start; what it shows."""
  from tello_mj.pipeline import files
  hidden = [r for r in records if turns[r["flight"]] is None]
  path.parent.mkdir(parents=True, exist_ok=True)
  files.write_png(path, report.trajectory_grid(hidden, evaluate.EvalConfig(flights=1).room, per_outcome=4))
  return {"pilot": key, "rooms": len(hidden)}


def load(path: pathlib.Path) -> dict:
  study = study_common.load(path, VERSION, None, "measure again (run without --write-only)")
  if "shipped" in study["pilots"]:  # measured before the recurrent pilot shipped: the thesis network
    study["pilots"] = study_common.legacy_named(study["pilots"])
    study["command"] = study["command"].replace("--pilots shipped,", f"--pilots {THESIS},")
    if study["maps"] and study["maps"]["pilot"] == "shipped":
      study["maps"]["pilot"] = THESIS
  return study


def kind_of(turns: int | None) -> str:
  for name, low, high in KINDS:
    if (turns is None and low is None) or (turns is not None and low is not None and low <= turns <= high):
      return name
  raise ValueError(f"turns {turns} out of range")


def _pct(part: int, whole: int) -> str:
  return f"{100 * part / whole:.1f}%" if whole else "-"


def section(study: dict) -> str:
  begin, end = docs.markers("search")
  rooms, pilots = study["rooms"], study["pilots"]
  kinds = [kind_of(t) for t in rooms["turns"]]
  n = len(kinds)
  lines = [begin, "## Memory: where the platform is out of view", "",
           f"{study['measured']}, `{study['command']}` on {study['machine']} (CPU only). The {n} test rooms "
           "(seed 0) by how far the drone, hovering at its start after takeoff, must turn in place (10 deg a "
           "command, either way) before its camera shows the platform; the oracle's optimal path flown "
           "command by command, and the pilots' test flights replayed pose by pose from their records "
           "(pilots named by their rows in the memory section: method@labelled samples).", "",
           "| room | share of rooms | median optimal path | oracle's commands before the platform shows (median) | "
           + " | ".join(f"{key}: landed (crashed)" for key in pilots) + " |",
           "|---|---:|---:|---:|" + "---:|" * len(pilots)]
  for name, _, _ in KINDS:
    mine = [i for i in range(n) if kinds[i] == name]
    if not mine:
      continue
    blind = [rooms["oracle_blind"][i] for i in mine if rooms["oracle_blind"][i] is not None]
    cells = []
    for p in pilots.values():
      out = [p["outcome"][i] for i in mine]
      cells.append(f"{_pct(out.count('landed_on_platform'), len(out))} ({_pct(out.count('crashed'), len(out))})")
    lines.append(f"| {name} | {_pct(len(mine), n)} (n={len(mine)}) | "
                 f"{np.median([rooms['bfs_length'][i] for i in mine]):.0f} | "
                 + (f"{np.median(blind):.0f}" if blind else "-") + " | " + " | ".join(cells) + " |")
  lines += ["", "Each pilot's flights by the room and by whether the platform ever showed in its camera during the "
            "flight (flights, and the share of them landed on the platform):", "",
            "| pilot | room | flights | saw the platform | of them landed | never saw it | of them landed |",
            "|---|---|---:|---:|---:|---:|---:|"]
  for key, p in pilots.items():
    for name, _, _ in KINDS:
      saw, never = seen_split(p, kinds, name)
      if saw or never:
        lines.append(f"| {key} | {name} | {len(saw) + len(never)} | {len(saw)} | {_pct(_landed(p, saw), len(saw))} | "
                     f"{len(never)} | {_pct(_landed(p, never), len(never))} |")
  lines += ["", *findings(study, kinds)]
  if study.get("maps"):
    lines += ["", f"`{study['maps']['pilot']}` in the {study['maps']['rooms']} rooms that hide the platform from the "
              "start, up to four flights of each outcome, top down (the platform green, the flight blue, the frame "
              "its outcome's colour):", "", f"![flights in rooms that hide the platform](../img/{MAPS.name})"]
  lines.append(end)
  return "\n".join(lines)


def seen_split(pilot: dict, kinds: list[str], kind: str) -> tuple[list[int], list[int]]:
  """The flights (indices) of rooms of `kind` in which the platform showed, and those it never did."""
  flown = [i for i, k in enumerate(kinds) if k == kind and pilot["outcome"][i] != "unreachable"]
  return [i for i in flown if pilot["first_seen"][i] is not None], [i for i in flown if pilot["first_seen"][i] is None]


def _landed(pilot: dict, flights: list[int]) -> int:
  return sum(pilot["outcome"][i] == "landed_on_platform" for i in flights)


def findings(study: dict, kinds: list[str]) -> list[str]:
  """The bullets: what share of the rooms hides the platform, whether the pilots find it where a
  turn shows it, and what they do where none does."""
  rooms, n = study["rooms"], len(kinds)
  out_of_view = sum(k != KINDS[0][0] for k in kinds)
  hidden = kinds.count(KINDS[-1][0])
  turned = [i for i, t in enumerate(rooms["turns"]) if t]  # a turn in place shows it
  blind = lambda group: np.median([rooms["oracle_blind"][i] for i in group  # noqa: E731
                                   if rooms["oracle_blind"][i] is not None])
  out = [f"- At takeoff the platform is out of view in {_pct(out_of_view, n)} of the rooms; turning in place "
         f"shows it in all but {_pct(hidden, n)}, which hide it from the start at every heading. The oracle, which "
         f"knows where it is, flies a median {blind(turned):.0f} commands before it shows where a turn shows it, "
         f"and {blind([i for i, k in enumerate(kinds) if k == KINDS[-1][0]]):.0f} where it is hidden."
         if turned and hidden else
         f"- At takeoff the platform is out of view in {_pct(out_of_view, n)} of the rooms, hidden from the start "
         f"at every heading in {_pct(hidden, n)}."]
  for key, p in study["pilots"].items():
    if key == SEARCHER:
      out.append(searcher_finding(p, rooms, kinds))
      continue
    saw = [i for i in turned if p["first_seen"][i] is not None]
    late = [p["first_seen"][i] - rooms["turns"][i] for i in saw]
    hid_saw, hid_never = seen_split(p, kinds, KINDS[-1][0])
    if saw:
      out.append(f"- `{key}`: where a turn in place shows the platform, it sees it in {len(saw)} of {len(turned)} "
                 f"flights, a median {np.median(late):.0f} commands after the fewest turns that show it, and lands "
                 f"in {_pct(_landed(p, saw), len(saw))} of those. In the rooms that hide it "
                 f"from the start it sees it in {len(hid_saw)} of {len(hid_saw) + len(hid_never)} flights and "
                 f"lands in {_pct(_landed(p, hid_saw), len(hid_saw))} of those, in {_landed(p, hid_never)} of "
                 f"the {len(hid_never)} where it never saw it.")
  out += taught_findings(study, kinds)
  if hidden:
    need = 1 - (1 - TARGET) * n / hidden
    out.append(f"- A pilot that landed in every room where the platform shows from the start would still have to "
               f"land in {_pct(max(need, 0.0) * hidden, hidden)} of the rooms that hide it from the start "
               f"to land {100 * TARGET:.0f}% of all flights (the memory pilot's target): there it must search, "
               "since no heading from the start shows where to go, and the optimal-path oracle never searches"
               + (f"; `{SEARCHER}` does, and the memory section's `-search-dagger` rows learn from it." if SEARCHER
                  in study["pilots"] else "."))
  return out


def taught_findings(study: dict, kinds: list[str]) -> list[str]:
  """A bullet per pilot taught by the searching oracle (a `-search-dagger` row), set against the
  pilots of the same method taught by the optimal-path oracle, in the rooms that hide the platform."""
  pilots, hidden = study["pilots"], [i for i, k in enumerate(kinds) if k == KINDS[-1][0]]
  out = []
  for key, p in pilots.items():
    method = key.split("@")[0]
    if not method.endswith("-search-dagger") or not hidden:
      continue
    others = [k for k in pilots if k.split("@")[0] == method.replace("-search-dagger", "-dagger")]
    versus = "; ".join(f"`{k}` {_pct(_landed(pilots[k], hidden), len(hidden))}" for k in others)
    saw = lambda q: sum(q["first_seen"][i] is not None for i in hidden)  # noqa: E731
    out.append(f"- `{key}`, taught by `{SEARCHER}`, lands in {_pct(_landed(p, hidden), len(hidden))} of the rooms "
               f"that hide the platform from the start and sees the platform in {saw(p)} of them"
               + (f" (taught by the optimal-path oracle: {versus}; seen in "
                  f"{', '.join(str(saw(pilots[k])) for k in others)})" if others else "")
               + (f"; `{SEARCHER}` itself lands in {_pct(_landed(pilots[SEARCHER], hidden), len(hidden))}."
                  if SEARCHER in pilots else "."))
  return out


def searcher_finding(p: dict, rooms: dict, kinds: list[str]) -> str:
  """The bullet on the searching oracle: where it lands, and the commands its search costs."""
  n, hidden = len(kinds), [i for i, k in enumerate(kinds) if k == KINDS[-1][0]]
  landed = {i for i, o in enumerate(p["outcome"]) if o == "landed_on_platform"}
  extra = lambda group: [p["length"][i] - rooms["bfs_length"][i] for i in group if i in landed]  # noqa: E731
  hid, rest = extra(hidden), extra([i for i in range(n) if kinds[i] != KINDS[-1][0]])
  return (f"- `{SEARCHER}` (tello_mj.pipeline.searching: it knows the room's walls and obstacles but not where the "
          f"platform is until its camera shows it) lands in {_pct(len(landed), n)} of the rooms and "
          f"{_pct(_landed(p, hidden), len(hidden))} of those that hide the platform from the start, and crashes "
          f"in {_pct(p['outcome'].count('crashed'), n)}. Its search costs a median "
          f"{np.median(hid):.0f} commands over the optimal path there (90th percentile "
          f"{np.percentile(hid, 90):.0f}, most {max(hid)}), {np.median(rest):.0f} elsewhere (90th percentile "
          f"{np.percentile(rest, 90):.0f}): a pilot that flew as it does would meet the target."
          if hid and rest else f"- `{SEARCHER}` lands in {_pct(len(landed), n)} of the rooms.")


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--rooms", type=int, default=1000)
  parser.add_argument("--pilots", default=f"{THESIS},thesis-dagger@100000,recurrent-64-dagger@100000,searching-oracle,"
                                           f"{SHIPPED_ROW},recurrent-64-search-dagger@50000",
                      help="memory study rows (method@samples) whose test flight records are on this machine, "
                           f"and `{THESIS}`")
  parser.add_argument("--maps", default=SHIPPED_ROW, help="the pilot whose flights in the hidden rooms are drawn "
                      "(default: the shipped model's row)")
  parser.add_argument("--workers", type=int, default=2, help=f"processes flying {THESIS}")
  parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/search"))
  parser.add_argument("--measurements", type=pathlib.Path, default=MEASUREMENTS)
  parser.add_argument("--doc", type=pathlib.Path, default=docs.RESULTS, help="the page section `search` goes to")
  parser.add_argument("--write-only", action="store_true",
                      help="write docs/research/results.md from the measurement file")
  args = parser.parse_args()
  if not args.write_only:
    args.out.mkdir(parents=True, exist_ok=True)
    study_common.save(args.measurements, measure(args), indent=None)
  docs.write_section("search", section(load(args.measurements)), args.doc)


if __name__ == "__main__":
  main()
