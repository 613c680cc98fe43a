"""How good and how fast is the labeller's optimal-path search? Its paths against the exact
reference (A* over exact poses, tello_mj.oracle.exact) on random rooms, its unreachable verdicts on
a sweep of platform placements around a landed drone in an empty room, and its time per search.

    python -m bench.bench_oracle --rooms 1000 --max-nodes 500000

Room k is the first draw of test stream k of seed 0 (no redraw), the drone landed at its start, so
rooms without a path count too. Timing: the first search in a room (its cost-to-go map built), then
one search and one optimal set from every state along the path (the map cached), as collection
labels a flight. Writes a section `oracle` into docs/benchmarks.md.
"""

import argparse
import collections
import datetime
import math
import os
import platform
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")

from research import docs  # noqa: E402
from tello_mj.oracle import costmap, labeller, planner  # noqa: E402
from tello_mj.oracle.exact import exact_search  # noqa: E402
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
  parser.add_argument("--radius", type=float, default=planner.GOAL_RADIUS, help="goal radius (m)")
  parser.add_argument("--no-write", action="store_true", help="print only")
  args = parser.parse_args()
  room, r = RoomConfig(), args.radius
  stage = Stage(room)
  drone = Drone(stage.model, stage.data)
  excess, verdicts = collections.Counter(), collections.Counter()
  first_ms, search_ms, set_ms, exact_ms, search_nodes = [], [], [], [], []
  for k in range(args.rooms):
    params = scene.sample_scene(room, flight.evaluation_rng(0, k))
    stage.load(params)
    drone.reset(scene.start_position(params), params.start.yaw)
    costmap.cost_to_go.cache_clear()
    t0 = time.perf_counter()
    path, _ = labeller.search(drone, params, r)
    t1 = time.perf_counter()
    best, _, proven = exact_search(drone, params, r, max_nodes=args.max_nodes)
    t2 = time.perf_counter()
    first_ms.append(1e3 * (t1 - t0))
    exact_ms.append(1e3 * (t2 - t1))
    if best is None:
      verdicts["exact: unreachable (proven)" if proven else "exact: over budget"] += 1
      if path is not None:
        verdicts["labeller finds a path, exact " + ("proves none" if proven else "over budget")] += 1
      else:
        verdicts["labeller: none, flood fill proves it" if labeller.proven_unreachable(drone, params, r)
                 else "labeller: none, no proof"] += 1
    elif path is None:
      verdicts["reachable, labeller finds no path"] += 1
    else:
      excess[len(path) - len(best)] += 1
    if path:  # label the flight: a search and an optimal set from every state on the path
      drone.reset(scene.start_position(params), params.start.yaw)
      for step, action in enumerate(path[:-1]):
        t0 = time.perf_counter()
        _, nodes = labeller.search(drone, params, r)
        t1 = time.perf_counter()
        labeller.optimal_set(drone, params, path[step:], r)
        t2 = time.perf_counter()
        search_ms.append(1e3 * (t1 - t0))
        set_ms.append(1e3 * (t2 - t1))
        search_nodes.append(nodes)
        drone.execute(action)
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
    path, _ = labeller.search(sweep_drone, params, r)
    sweep["labeller: unreachable"] += path is None
    best, _, proven = exact_search(sweep_drone, params, r, max_nodes=args.max_nodes)
    sweep["exact: unreachable"] += best is None
    if path is not None and best is not None:
      sweep["labeller longer than exact"] += len(path) > len(best)
  compared = sum(excess.values())

  def q(values, p):
    return statistics.quantiles(values, n=100, method="inclusive")[p - 1] if len(values) > 1 else values[0]

  lines = [BEGIN, "## Oracle: the labeller against the exact reference, and its speed", "",
           f"{datetime.date.today()}, `python -m bench.bench_oracle --rooms {args.rooms} --max-nodes "
           f"{args.max_nodes}" + (f" --radius {r}" if r != planner.GOAL_RADIUS else "") + f"` on "
           f"{platform.machine()}, {os.cpu_count()} cores. Goal: a landing within {r:.2f} m of the platform "
           f"centre. Room k is the first draw of test stream k (seed 0), the drone landed at its start.", "",
           "| labeller's path minus exact path (commands) | rooms | share of rooms with both |", "|---:|---:|---:|"]
  for d in sorted(excess):
    lines.append(f"| {d:+d} | {excess[d]:,} | {100 * excess[d] / compared:.1f}% |")
  lines += ["", "| verdict | rooms |", "|---|---:|"]
  for name, n in sorted(verdicts.items()):
    lines.append(f"| {name} | {n:,} |")
  within = sum(n for d, n in excess.items() if d <= 1)
  lines += ["", f"Paths at most 1 command longer than exact: {100 * within / max(compared, 1):.1f}% of the "
            f"{compared:,} rooms both searches solved; mean excess "
            f"{sum(d * n for d, n in excess.items()) / max(compared, 1):.3f} commands. Exact search: median "
            f"{statistics.median(exact_ms):.1f} ms, max {max(exact_ms) / 1e3:.1f} s per room.", "",
           "| labeller, per call | calls | median ms | 99th percentile ms | max ms |", "|---|---:|---:|---:|---:|",
           f"| first search in a room (builds the cost-to-go map where the bound alone runs out) | {len(first_ms):,} | "
           f"{statistics.median(first_ms):.1f} | {q(first_ms, 99):.1f} | {max(first_ms):.0f} |",
           f"| search from a state of the flight (map cached) | {len(search_ms):,} | "
           f"{statistics.median(search_ms):.2f} | {q(search_ms, 99):.1f} | {max(search_ms):.0f} |",
           f"| optimal set of that state (path known; up to two searches of at most {labeller.SET_NODES:,} nodes) | "
           f"{len(set_ms):,} | {statistics.median(set_ms):.2f} | "
           f"{q(set_ms, 99):.1f} | {max(set_ms):.0f} |", "",
           f"Nodes expanded per search along the flights: median {statistics.median(search_nodes):,.0f}, "
           f"max {max(search_nodes):,}.", "",
           f"Empty-room sweep ({len(placements)} placements: platform 0.5-2.4 m from a drone landed at "
           "the centre, every 15 deg of bearing, drone headings 0 and 45 deg): the labeller calls "
           f"{sweep['labeller: unreachable']} unreachable, the exact search {sweep['exact: unreachable']}; "
           f"the labeller's path is longer than exact in {sweep['labeller longer than exact']}.", END]
  section = "\n".join(lines)
  print(section)
  if not args.no_write:
    docs.write_section("oracle", section)


if __name__ == "__main__":
  main()
