"""The optimal-path labeller: A* over the drone's exact poses, guided by the room's cost-to-go.

Poses are nodes of the search; two are the same node when their positions share a 1 cm cube and
their heading and flying flag agree (positions themselves are never rounded, so paths replay
exactly in flight). A search first tries A* with the admissible `planner.lower_bound` alone, for
QUICK_NODES nodes: that finds the shortest path in most rooms. Where it runs out (rooms with
detours, whose turns the bound cannot see), it searches again with h the larger of the bound and
the room's cost-to-go map (costmap.py), built once per room; the map is an estimate, so such a path
can be a command or two longer than the shortest one (measured against exact.py in
bench/bench_oracle.py and docs/benchmarks.md). Where the map sees no way either, the flood fill
(`costmap.disconnected`) is asked first: a proven unreachable room returns None at once, and an
unproven one gets NO_WAY_NODES nodes (gaps the fill lets through but the drone's moves cannot
thread; flight.shortest_path then asks the exact search). Where the search finds nothing,
`proven_unreachable` says whether that is proven.
"""

import heapq
import math

import numpy as np

from tello_mj.actions import CCW, CW, FORWARD, LAND, TAKEOFF
from tello_mj.oracle import costmap, planner
from tello_mj.oracle.planner import GOAL_RADIUS, STEP
from tello_mj.sim.drone import Drone
from tello_mj.sim.scene import SceneParams

KEY = 100.0  # node keys: positions floored to 1 cm
MARGIN = 1  # the cost-to-go map's estimate less this guides the search
MAX_NODES = 100_000  # node budget of one search (a search along a flight expands a median of ~13)
QUICK_NODES = 300  # nodes of the first try, guided by the admissible bound alone (no map)
NO_WAY_NODES = 5_000  # node budget where the map sees no way and the flood fill proves nothing
SET_NODES = 2_000  # node budget of an optimal set's search from a successor (docs/decisions.md)


def search(drone: Drone, params: SceneParams, radius: float = GOAL_RADIUS, max_nodes: int = MAX_NODES,
           max_length: int | None = None, guided: bool = True):
  """Shortest command list (action indices) from the drone's pose to a landing within `radius` of
  the platform centre: (path or None, nodes expanded). max_length: look only at poses whose
  estimated total (g + h) is at most this many commands, None when none of them lands. guided
  False: the first try only (no map is built)."""
  problem = planner.make_problem(drone, params, radius)
  limit = math.inf if max_length is None else max_length
  path, quick = _Search(problem, drone).run(min(QUICK_NODES, max_nodes), limit)
  if path is not None or quick < QUICK_NODES or not guided:
    return path, quick  # found, or the bound alone proved that none is short enough
  cost = _room_map(problem, params)
  if _map_has_no_way(problem, cost):
    if proven_unreachable(drone, params, radius):
      return None, quick  # a proof costs a few ms; the search would spend its whole budget
    max_nodes = min(max_nodes, NO_WAY_NODES)
  path, expanded = _Search(problem, drone, cost).run(max_nodes, limit)
  return path, quick + expanded


def guided_search(drone: Drone, params: SceneParams, radius: float = GOAL_RADIUS, max_nodes: int = MAX_NODES):
  """`search`'s second stage alone (guided by the room's map), for a caller whose first try
  (`search(..., guided=False)`) found nothing: (path or None, nodes expanded)."""
  problem = planner.make_problem(drone, params, radius)
  return _Search(problem, drone, _room_map(problem, params)).run(max_nodes, math.inf)


def proven_unreachable(drone: Drone, params: SceneParams, radius: float = GOAL_RADIUS) -> bool:
  """True when no free path at flight height joins the drone to the goal disk, or a landed drone
  cannot take off: no command sequence can land on the platform."""
  problem = planner.make_problem(drone, params, radius)
  if not problem.start_flying and drone.ray(problem.start, planner.UP) <= problem.takeoff_height:
    return True
  return costmap.disconnected(params, problem.start[:2], _flight_height(problem), radius)


def map_says_unreachable(drone: Drone, params: SceneParams, radius: float = GOAL_RADIUS) -> bool:
  """True when the room's cost-to-go map has no way from the drone's cell and heading (an estimate,
  not a proof: see `proven_unreachable`)."""
  problem = planner.make_problem(drone, params, radius)
  return _map_has_no_way(problem, _room_map(problem, params))


def _map_has_no_way(problem: planner.Problem, cost: np.ndarray) -> bool:
  x, y, _ = problem.start
  return math.isinf(cost[(*costmap.cell_of(x, y, cost.shape), problem.key_offset % 36)])


def optimal_set(drone: Drone, params: SceneParams, path: list[int] | None = None,
                radius: float = GOAL_RADIUS) -> int:
  """5-bit mask of the commands that start an optimal path from the drone's state (bit a = action a).

  A command is in the set when it is allowed, its move is clear, and the search from where it leads,
  looking only at poses whose estimated total is at most one command less than the path from here,
  finds a path within SET_NODES nodes (ties are common: cw or ccw when the platform is behind, turn-then-forward or
  forward-then-turn); a command whose admissible lower bound already rules that out is not searched. `path`, the search's path from here when
  already known, saves a search. 0 when the platform cannot be reached.
  """
  if path is None:
    path, _ = search(drone, params, radius)
  if not path:
    return 0
  if len(path) == 1:
    return 1 << LAND  # a landing ends the flight: it is optimal only on the platform
  if not drone.flying:
    return 1 << TAKEOFF  # the only command a landed drone has
  mask = 1 << path[0]
  problem = planner.make_problem(drone, params, radius)
  x, y, _ = problem.start
  position, yaw = drone.position.copy(), drone.yaw
  rest_max = len(path) - 1
  try:
    for action in (FORWARD, CW, CCW):
      if action == path[0]:
        continue
      if action == FORWARD:
        c, s = problem.headings[0]
        if planner.lower_bound(x + STEP * c, y + STEP * s, 0, True, problem) > rest_max:
          continue
        if not drone.path_clear((STEP, 0.0, 0.0), position, yaw):
          continue
        drone.teleport(position + STEP * np.array([math.cos(yaw), math.sin(yaw), 0.0]), yaw)
      else:
        if planner.lower_bound(x, y, 35 if action == CW else 1, True, problem) > rest_max:
          continue
        drone.teleport(position, yaw + (planner.TURN if action == CCW else -planner.TURN))
      rest, _ = search(drone, params, radius, max_nodes=SET_NODES, max_length=rest_max)
      if rest is not None:  # (a search from a successor can beat the path's suffix)
        mask |= 1 << action
  finally:
    drone.teleport(position, yaw)
  return mask


def _flight_height(problem: planner.Problem) -> float:
  return problem.start[2] + (0.0 if problem.start_flying else problem.takeoff_height)


def _room_map(problem: planner.Problem, params: SceneParams) -> np.ndarray:
  """The room's cost-to-go map (cached) for the problem's flight height, headings and radius."""
  yaw0 = problem.start_yaw - planner.TURN * problem.key_offset  # the map's heading 0, in [-5, 5] deg
  return costmap.cost_to_go(params, round(_flight_height(problem), 6), round(yaw0, 9), radius=problem.radius)


class _Search:
  """One A* search; see the module docstring."""

  def __init__(self, problem: planner.Problem, drone: Drone, cost: np.ndarray | None = None):
    self.problem, self.drone, self.cost = problem, drone, cost  # cost: the room's map, None: bound only

  def heuristic(self, x: float, y: float, k: int, flying: bool) -> float:
    p = self.problem
    bound = planner.lower_bound(x, y, k, flying, p)
    if self.cost is None:
      return bound
    i, j = costmap.cell_of(x, y, self.cost.shape)
    guess = self.cost[i, j, (p.key_offset + k) % 36] + (0 if flying else 1) - MARGIN
    return bound if guess == math.inf or guess < bound else float(guess)

  def run(self, max_nodes: int, limit: float):
    p, drone = self.problem, self.drone
    h, (gx, gy), r2 = p.takeoff_height, p.goal, p.radius**2
    start = (*p.start, 0, p.start_flying)

    def key(pose):
      x, y, z, k, f = pose
      return (math.floor(x * KEY), math.floor(y * KEY), math.floor(z * KEY), k, f)

    best = {key(start): 0}
    parents = {key(start): (None, None)}
    frontier = [(self.heuristic(start[0], start[1], 0, start[4]), 0, 0, start)]
    tie = expanded = 0
    while frontier and expanded < max_nodes:
      _, neg_g, _, pose = heapq.heappop(frontier)
      g = -neg_g
      node = key(pose)
      if best[node] < g:
        continue  # reached by a shorter way after this entry was queued
      expanded += 1
      x, y, z, k, flying = pose
      if flying and (x - gx) ** 2 + (y - gy) ** 2 < r2:
        return planner.backtrack(parents, node) + [LAND], expanded
      if not flying:
        children = [(TAKEOFF, (x, y, z + h, k, True))] if drone.ray(pose[:3], planner.UP) > h else []
      else:
        c, s = p.headings[k]
        children = [(CW, (x, y, z, (k - 1) % 36, True)), (CCW, (x, y, z, (k + 1) % 36, True))]
        if drone.ray(pose[:3], (c, s, 0.0)) > STEP:
          children.insert(0, (FORWARD, (x + STEP * c, y + STEP * s, z, k, True)))
      for action, child in children:
        child_key = key(child)
        if best.get(child_key, math.inf) <= g + 1:
          continue
        f = g + 1 + self.heuristic(child[0], child[1], child[3], child[4])
        if f > limit:
          continue
        best[child_key] = g + 1
        parents[child_key] = (node, action)
        tie += 1
        heapq.heappush(frontier, (f, -(g + 1), tie, child))  # deeper first among equal f
    return None, expanded

