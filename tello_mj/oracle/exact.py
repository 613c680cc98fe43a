"""The exact reference for optimal paths: A* over the drone's exact poses with an admissible bound
only, to measure the labeller against (tests, bench/bench_oracle.py).

A pose is (x, y, z, k, flying) as in planner.py, computed with the same floating-point operations.
Two poses are the same node only when their positions agree to 1 mm (and heading and flying flag
agree), so no pose that could land on the platform is ever dropped for another one nearby. The
heuristic is `planner.lower_bound` (admissible: forwards for the distance, turns for the angle by
which the goal lies outside the heading, one `land`, one `takeoff` for a landed drone); a node
reached again by a shorter way is searched again, so the path is the shortest.
"""

import heapq
import math

from tello_mj.actions import CCW, CW, FORWARD, LAND, TAKEOFF
from tello_mj.oracle import planner
from tello_mj.oracle.planner import STEP
from tello_mj.sim.drone import Drone
from tello_mj.sim.scene import SceneParams

MM = 1000.0  # node keys: positions rounded to 1 mm


def exact_search(drone: Drone, params: SceneParams, radius: float = planner.GOAL_RADIUS,
                 max_nodes: int = 2_000_000):
  """Shortest command list from the drone's pose to a landing within `radius` of the platform.

  Returns (path, nodes expanded, proven): path None and proven True when no path exists (the search
  ran out of poses); path None and proven False when `max_nodes` ran out first.
  """
  problem = planner.make_problem(drone, params, radius)
  h = problem.takeoff_height
  up = planner.UP
  start = (*problem.start, 0, problem.start_flying)
  gx, gy = problem.goal
  r2 = radius * radius

  def key(pose):
    x, y, z, k, f = pose
    return (round(x * MM), round(y * MM), round(z * MM), k, f)

  best = {key(start): 0}
  parents = {key(start): (None, None)}
  tie = 0
  frontier = [(planner.lower_bound(start[0], start[1], 0, start[4], problem), 0, tie, start)]
  expanded = 0
  while frontier and expanded < max_nodes:
    _, neg_g, _, pose = heapq.heappop(frontier)
    g = -neg_g
    node = key(pose)
    if best[node] < g:
      continue  # a shorter way to this node was found after this entry was queued
    expanded += 1
    x, y, z, k, flying = pose
    if flying and (x - gx) ** 2 + (y - gy) ** 2 < r2:
      return planner.backtrack(parents, node) + [LAND], expanded, True
    children = []
    if not flying:
      if drone.ray(pose[:3], up) > h:
        children.append((TAKEOFF, (x, y, z + h, k, True)))
    else:
      c, s = problem.headings[k]
      if drone.ray(pose[:3], (c, s, 0.0)) > STEP:
        children.append((FORWARD, (x + STEP * c, y + STEP * s, z, k, True)))
      children.append((CW, (x, y, z, (k - 1) % 36, True)))
      children.append((CCW, (x, y, z, (k + 1) % 36, True)))
    for action, child in children:
      child_key = key(child)
      if best.get(child_key, math.inf) <= g + 1:
        continue
      best[child_key] = g + 1
      parents[child_key] = (node, action)
      tie += 1
      f = g + 1 + planner.lower_bound(child[0], child[1], child[3], child[4], problem)
      heapq.heappush(frontier, (f, -(g + 1), tie, child))  # deeper first among equal f
  return None, expanded, not frontier

