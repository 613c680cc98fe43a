"""How good is the fast optimal-path search? Its paths against the exact reference (A* over exact
poses, tello_mj.oracle.exact) on random rooms, and its unreachable verdicts on a sweep of platform
placements around a landed drone in an empty room.

    python bench/bench_oracle.py --rooms 1000 --max-nodes 500000

Room k is the first draw of test stream k of seed 0 (no redraw), the drone landed at its start, so
rooms without a path count too. Writes a section `oracle` into docs/benchmarks.md.
"""

import argparse
import collections
import datetime
import math
import os
import pathlib
import platform
import statistics
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tools"))  # docs.py
import docs  # noqa: E402
from tello_mj.oracle import planner  # noqa: E402
from tello_mj.oracle.exact import exact_search  # noqa: E402
from tello_mj.oracle.labeller import fast_bfs  # noqa: E402
from tello_mj.pipeline import flight  # noqa: E402
from tello_mj.sim import scene  # noqa: E402
from tello_mj.sim.config import RoomConfig  # noqa: E402
from tello_mj.sim.drone import Drone  # noqa: E402
from tello_mj.sim.stage import Stage  # noqa: E402

BEGIN, END = docs.markers("oracle")
CENTRE = (1.65, 1.65)


def sweep_placements(room: RoomConfig = RoomConfig()):
  """(platform x, y, drone yaw) around a drone landed at the room's centre: distances 0.5-2.4 m
  every 0.1 m, bearings every 15 deg, drone headings 0 and 45 deg; only placements whose platform
  lies wholly inside the room."""
  half = room.platform_size / 2
  out = []
  for i in range(20):
    d = 0.5 + 0.1 * i
    for b in range(24):
      x = CENTRE[0] + d * math.cos(math.radians(15 * b))
      y = CENTRE[1] + d * math.sin(math.radians(15 * b))
      if half <= x <= room.size[0] - half and half <= y <= room.size[1] - half:
        out += [(x, y, 0.0), (x, y, math.radians(45))]
  return out


def sweep_scene(x: float, y: float, yaw: float, room: RoomConfig = RoomConfig()) -> scene.SceneParams:
  return scene.SceneParams(room=room, platform=scene.Pose2D(x, y, 0.0), start=scene.Pose2D(*CENTRE, yaw),
                           obstacles=())


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--rooms", type=int, default=1000)
  parser.add_argument("--max-nodes", type=int, default=500_000, help="node budget of the exact search")
  parser.add_argument("--no-write", action="store_true", help="print only")
  args = parser.parse_args()
  room = RoomConfig()
  stage = Stage(room)
  drone = Drone(stage.model, stage.data)
  excess, verdicts, fast_ms, exact_ms = collections.Counter(), collections.Counter(), [], []
  for k in range(args.rooms):
    params = scene.sample_scene(room, flight.evaluation_rng(0, k))
    stage.load(params)
    drone.reset(scene.start_position(params), params.start.yaw)
    t0 = time.perf_counter()
    path, _ = fast_bfs(drone, params)
    t1 = time.perf_counter()
    best, _, proven = exact_search(drone, params, max_nodes=args.max_nodes)
    t2 = time.perf_counter()
    fast_ms.append(1e3 * (t1 - t0))
    exact_ms.append(1e3 * (t2 - t1))
    if best is None:
      verdicts["unreachable (proven)" if proven else "exact search over budget"] += 1
      if path is not None and proven:
        verdicts["fast search found a path the exact search proves impossible"] += 1
    elif path is None:
      verdicts["reachable, fast search says unreachable"] += 1
    else:
      excess[len(path) - len(best)] += 1
    if k % 50 == 49:
      print(k + 1, dict(excess), dict(verdicts), flush=True)
  placements = sweep_placements(room)
  sweep = collections.Counter()
  sweep_stage = Stage(room)
  sweep_drone = Drone(sweep_stage.model, sweep_stage.data)
  for x, y, yaw in placements:
    params = sweep_scene(x, y, yaw, room)
    sweep_stage.load(params)
    sweep_drone.reset(scene.start_position(params), yaw)
    path, _ = fast_bfs(sweep_drone, params)
    sweep["fast: unreachable"] += path is None
    best, _, proven = exact_search(sweep_drone, params, max_nodes=args.max_nodes)
    sweep["exact: unreachable"] += best is None
    if path is not None and best is not None:
      sweep["fast longer than exact"] += len(path) > len(best)
  compared = sum(excess.values())
  lines = [BEGIN, "## Oracle: the fast search against the exact reference", "",
           f"{datetime.date.today()}, `python bench/bench_oracle.py --rooms {args.rooms} --max-nodes "
           f"{args.max_nodes}` on {platform.machine()}, {os.cpu_count()} cores. Goal: a landing within "
           f"{planner.GOAL_RADIUS:.2f} m of the platform centre; lattice cell {100 * planner.CELL:.1f} cm. "
           f"Room k is the first draw of test stream k (seed 0), the drone landed at its start.", "",
           "| fast path minus exact path (commands) | rooms | share of rooms with both |", "|---:|---:|---:|"]
  for d in sorted(excess):
    lines.append(f"| {d:+d} | {excess[d]:,} | {100 * excess[d] / compared:.1f}% |")
  lines += ["", "| verdict | rooms |", "|---|---:|"]
  for name, n in sorted(verdicts.items()):
    lines.append(f"| {name} | {n:,} |")
  within = sum(n for d, n in excess.items() if d <= 1)
  lines += ["", f"Paths at most 1 command longer than exact: {100 * within / max(compared, 1):.1f}% of the "
            f"{compared:,} rooms both searches solved; mean excess "
            f"{sum(d * n for d, n in excess.items()) / max(compared, 1):.2f} commands. Time per room: "
            f"fast search median {statistics.median(fast_ms):.1f} ms (max {max(fast_ms):.0f}), exact search "
            f"median {statistics.median(exact_ms):.0f} ms (max {max(exact_ms) / 1e3:.1f} s).", "",
           f"Empty-room sweep ({len(placements)} placements: platform 0.5-2.4 m from a drone landed at "
           "the centre, every 15 deg of bearing, drone headings 0 and 45 deg): the fast search calls "
           f"{sweep['fast: unreachable']} unreachable, the exact search {sweep['exact: unreachable']}; "
           f"the fast path is longer than exact in {sweep['fast longer than exact']}.", END]
  section = "\n".join(lines)
  print(section)
  if not args.no_write:
    docs.write_section("oracle", section)


if __name__ == "__main__":
  main()
