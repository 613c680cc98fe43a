"""The optimal-path labeller: A* over the drone's exact poses, guided by the room's cost-to-go.

Poses are nodes of the search; two are the same node when their positions share a 1 cm cube and
their heading and flying flag agree (positions themselves are never rounded, so paths replay
exactly in flight). A search first tries A* with the admissible `planner.lower_bound` alone, for
QUICK_NODES nodes: that finds the shortest path in most rooms. Where it runs out (rooms with
detours, whose turns the bound cannot see), it searches again with h the larger of the bound and
the room's cost-to-go map (costmap.py) less one command, built once per room, for 600 nodes;
where that runs out too (long detours, where the margin leaves thousands of near-optimal orderings
of the same turns to expand), a weighted search (f = g + 1.3 h, h the map itself) finishes within
the budget (STAGES). The map is an estimate, so such a path can be a command or two longer than the
shortest one (measured against exact.py in bench/bench_oracle.py and docs/benchmarks.md; the
stages' budgets in docs/decisions.md). Where the map sees no way, the flood
fill (`costmap.disconnected`) is asked first: a proven unreachable room returns None at once, and an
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
MAX_NODES = 100_000  # node budget of one search (a search along a flight expands a median of ~13)
QUICK_NODES = 300  # nodes of the first try, guided by the admissible bound alone (no map)
NO_WAY_NODES = 1_000  # node budget where the map sees no way and the flood fill proves nothing
STAGES = ((1, 1.0, 600), (0, 1.3, None))  # the map-guided stages: (margin, weight on h, nodes)
SET_NODES = 2_000  # node budget of an optimal set's search from a successor (docs/decisions.md)
SET_STAGES = ((1, 1.3, None),)  # a successor's map-guided search: weighted, the map less one command
SET_DETOUR = 5  # commands of path over the bound from which a state's successors go straight to the map


def search(drone: Drone, params: SceneParams, radius: float = GOAL_RADIUS, max_nodes: int = MAX_NODES,
           max_length: int | None = None, guided: bool = True, quick_nodes: int = QUICK_NODES,
           stages: tuple = STAGES):
  """Shortest command list (action indices) from the drone's pose to a landing within `radius` of
  the platform centre: (path or None, nodes expanded). max_length: look only at poses whose
  estimated total (g + h) is at most this many commands, None when none of them lands. guided
  False: the first try only (no map is built). quick_nodes: the first try's budget (0: straight to
  the map); stages: the map-guided stages."""
  problem = planner.make_problem(drone, params, radius)
  limit = math.inf if max_length is None else max_length
  path, quick = _Search(problem, drone).run(min(quick_nodes, max_nodes), limit)
  if path is not None or quick < quick_nodes or not guided:
    return path, quick  # found, or the bound alone proved that none is short enough
  cost = _room_map(problem, params)
  if _map_has_no_way(problem, cost):
    if proven_unreachable(drone, params, radius):
      return None, quick  # a proof costs a few ms; the search would spend its whole budget
    max_nodes = min(max_nodes, NO_WAY_NODES)
  path, expanded = _guided(problem, drone, cost, max_nodes - quick, limit, stages)
  return path, quick + expanded


def guided_search(drone: Drone, params: SceneParams, radius: float = GOAL_RADIUS, max_nodes: int = MAX_NODES):
  """`search`'s map-guided stages alone, for a caller whose first try
  (`search(..., guided=False)`) found nothing: (path or None, nodes expanded)."""
  problem = planner.make_problem(drone, params, radius)
  return _guided(problem, drone, _room_map(problem, params), max_nodes, math.inf, STAGES)


def _guided(problem: planner.Problem, drone: Drone, cost: np.ndarray, budget: int, limit: float, stages: tuple):
  """The map-guided `stages` within `budget` nodes: each for its nodes (the last for the rest),
  until one finds a path or proves that none is within the limit."""
  total = 0
  for k, (margin, weight, nodes) in enumerate(stages):
    last = k == len(stages) - 1 or budget - total <= nodes
    room = budget - total if last else nodes
    path, expanded = _Search(problem, drone, cost, margin, weight).run(room, limit)
    total += expanded
    if path is not None or expanded < room or last:
      return path, total
  return None, total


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

  A command is in the set when it is allowed, its move is clear, and `successor_search` from where
  it leads finds a path at least one command shorter than the path from here (ties are common: cw or
  ccw when the platform is behind, turn-then-forward or forward-then-turn); a command whose
  admissible lower bound already rules that out is not searched. `path`, the search's path from
  here when already known, saves a search. 0 when the platform cannot be reached.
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
  detour = is_detour(path, problem)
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
      rest, _ = successor_search(drone, params, radius, rest_max, detour)
      if rest is not None:  # (a search from a successor can beat the path's suffix)
        mask |= 1 << action
  finally:
    drone.teleport(position, yaw)
  return mask


def is_detour(path: list[int], problem: planner.Problem) -> bool:
  """True when `path` from the problem's start is SET_DETOUR or more commands longer than the
  admissible bound there: a detour, whose turns the bound cannot see (its successors' searches
  skip the bound's first try)."""
  x, y, _ = problem.start
  return len(path) - planner.lower_bound(x, y, 0, problem.start_flying, problem) >= SET_DETOUR


def successor_search(drone: Drone, params: SceneParams, radius: float, rest_max: int, detour: bool):
  """An optimal set's search from a successor (the drone's pose): a path of at most `rest_max`
  commands within SET_NODES nodes, looking only at poses whose estimated total is at most that;
  (path or None, nodes expanded). The bound's first try, then the weighted stage (SET_STAGES);
  `detour` (`is_detour` of the state the successor follows) skips the first try."""
  return search(drone, params, radius, max_nodes=SET_NODES, max_length=rest_max,
                quick_nodes=0 if detour else QUICK_NODES, stages=SET_STAGES)


def _flight_height(problem: planner.Problem) -> float:
  return problem.start[2] + (0.0 if problem.start_flying else problem.takeoff_height)


def _room_map(problem: planner.Problem, params: SceneParams) -> np.ndarray:
  """The room's cost-to-go map (cached) for the problem's flight height, headings and radius."""
  yaw0 = problem.start_yaw - planner.TURN * problem.key_offset  # the map's heading 0, in [-5, 5] deg
  return costmap.cost_to_go(params, round(_flight_height(problem), 6), round(yaw0, 9), radius=problem.radius)


class _Search:
  """One A* search; see the module docstring.

  The inner loop is written for CPython: a node's key is one int (positions floored to 1 cm; the
  height needs no key, flying poses all share one), the map is read through a memoryview, and the
  bound's terms that depend on the position only are worked out once for a node's two turns. The
  arithmetic is `planner.lower_bound`'s, operation for operation, so the numbers are the same.
  """

  def __init__(self, problem: planner.Problem, drone: Drone, cost: np.ndarray | None = None,
               margin: float = 1, weight: float = 1.0):
    self.problem, self.drone, self.cost = problem, drone, cost  # cost: the room's map, None: bound only
    self.margin, self.weight = margin, weight

  def run(self, max_nodes: int, limit: float):
    p, ray = self.problem, self.drone.ray
    h, (gx, gy), radius = p.takeoff_height, p.goal, p.radius
    r2, headings, up = radius**2, p.headings, planner.UP
    floor, hypot, atan2, asin, ceil, inf = math.floor, math.hypot, math.atan2, math.asin, math.ceil, math.inf
    turn, step, offset, margin, weight = planner.TURN, STEP, p.key_offset, self.margin, self.weight
    if self.cost is None:
      flat = None
    else:
      flat = memoryview(self.cost.reshape(-1))
      cell, ny = costmap.MAP_CELL, self.cost.shape[1]

    def position_terms(x, y):
      """(dx, dy, forwards, asin(r / d)) of planner.lower_bound, or None inside the goal disk."""
      dx, dy = gx - x, gy - y
      d = hypot(dx, dy)
      if d < radius:
        return None
      return dx, dy, ceil((d - radius) / step - 1e-9), asin(radius / d)

    def heuristic(x, y, k, flying, terms):
      if terms is None:
        bound = 1 if flying else 2
      else:
        dx, dy, forwards, half = terms
        c, s = headings[k]
        alpha = abs(atan2(dx * s - dy * c, dx * c + dy * s)) - half
        turns = ceil(alpha / turn - 1e-9)
        bound = forwards + (turns if turns > 0 else 0) + (1 if flying else 2)
      if flat is None:
        return bound
      guess = flat[(int(x // cell) * ny + int(y // cell)) * 36 + (offset + k) % 36] + (0 if flying else 1) - margin
      return bound if guess == inf or guess < bound else guess

    def key(x, y, k, flying):
      return ((floor(x * KEY) * 4096 + floor(y * KEY)) * 36 + k) * 2 + flying

    x0, y0, z0 = p.start
    start = (x0, y0, z0, 0, p.start_flying)
    start_key = key(x0, y0, 0, p.start_flying)
    best = {start_key: 0}
    parents = {start_key: (None, None)}
    frontier = [(heuristic(x0, y0, 0, p.start_flying, position_terms(x0, y0)), 0, 0, start)]
    push, pop = heapq.heappush, heapq.heappop
    tie = expanded = 0
    while frontier and expanded < max_nodes:
      _, neg_g, _, pose = pop(frontier)
      x, y, z, k, flying = pose
      node = key(x, y, k, flying)
      g = -neg_g
      if best[node] < g:
        continue  # reached by a shorter way after this entry was queued
      expanded += 1
      if flying and (x - gx) ** 2 + (y - gy) ** 2 < r2:
        return planner.backtrack(parents, node) + [LAND], expanded
      g1 = g + 1
      if not flying:
        if ray((x, y, z), up) <= h:
          continue
        children = ((TAKEOFF, x, y, z + h, k),)
      else:
        c, s = headings[k]
        cw, ccw = (k - 1) % 36, (k + 1) % 36
        if ray((x, y, z), (c, s, 0.0)) > step:
          children = ((FORWARD, x + step * c, y + step * s, z, k), (CW, x, y, z, cw), (CCW, x, y, z, ccw))
        else:
          children = ((CW, x, y, z, cw), (CCW, x, y, z, ccw))
      terms = here = None
      for action, cx, cy, cz, ck in children:
        child = key(cx, cy, ck, True)
        if best.get(child, inf) <= g1:
          continue
        if action == FORWARD:
          estimate = heuristic(cx, cy, ck, True, position_terms(cx, cy))
        else:
          if here is None:
            here, terms = True, position_terms(x, y)
          estimate = heuristic(cx, cy, ck, True, terms)
        if g1 + estimate > limit:
          continue
        f = g1 + weight * estimate
        best[child] = g1
        parents[child] = (node, action)
        tie += 1
        push(frontier, (f, -g1, tie, (cx, cy, cz, ck, True)))  # deeper first among equal f
    return None, expanded
