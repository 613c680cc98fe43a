"""Optimal flight paths: breadth-first search over drone poses (thesis Algorithm 3).

The learning action set is 0 takeoff, 1 land, 2 forward 20 cm, 3 cw 10 deg, 4 ccw 10 deg. A pose is
(x, y, z, k, flying) with the heading yaw = start_yaw + k * 10 deg, so headings are exact integers and
the reference and the fast search below compute bit-identical positions. Poses are deduplicated by
(cube of the position with edge 20/sqrt(2) cm, heading rounded to 10 deg, flying flag); the first pose
to reach a key wins. A successor exists only for a command the SDK allows whose path is clear, by
the same `Drone.free_distance` ray casts that flight uses. The goal is reached by a `land` that ends
within 0.10 m (horizontally) of the platform centre. Any other landing ends the flight outside the
platform (as a test flight does), so the search never continues from a landed pose: a path may not
land on an obstacle to take off again higher up (docs/decisions.md).
"""

import collections
import dataclasses
import math

from tello_mj.actions import CCW, CW, FORWARD, LAND, TAKEOFF
from tello_mj.actions import FORWARD_M as STEP
from tello_mj.actions import TURN_RAD as TURN
from tello_mj.sim.drone import Drone
from tello_mj.sim.scene import SceneParams, landing_drop

CELL = STEP / math.sqrt(2)  # visited-cube edge (m)
GOAL_RADIUS = 0.10  # landing within this of the platform centre ends the search (m)
UP, DOWN = (0.0, 0.0, 1.0), (0.0, 0.0, -1.0)


@dataclasses.dataclass(frozen=True)
class Problem:
  """What a search needs besides ray casts: start pose, platform centre and the pose lattice."""

  start: tuple[float, float, float]  # collision-box centre (m)
  start_yaw: float  # (rad)
  start_flying: bool
  goal: tuple[float, float]  # platform centre (x, y) (m)
  takeoff_height: float
  headings: list  # 36 unit (cos, sin) of start_yaw + k * 10 deg
  key_offset: int  # heading key of k = 0: round(start_yaw / 10 deg)


def make_problem(drone: Drone, params: SceneParams) -> Problem:
  """The search problem from the drone's current pose in the scene `params`."""
  yaw = drone.yaw
  yaws = [yaw + k * TURN for k in range(36)]
  headings = [(math.cos(a), math.sin(a)) for a in yaws]
  return Problem(start=tuple(float(v) for v in drone.position), start_yaw=yaw,
                 start_flying=drone.flying, goal=(params.platform.x, params.platform.y),
                 takeoff_height=drone.config.takeoff_height, headings=headings,
                 key_offset=round(math.degrees(yaw) / 10))


def pose_key(x: float, y: float, z: float, k: int, flying: bool, problem: Problem) -> tuple:
  return (math.floor(x / CELL), math.floor(y / CELL), math.floor(z / CELL),
          (problem.key_offset + k) % 36, flying)


def is_goal(x: float, y: float, problem: Problem) -> bool:
  gx, gy = problem.goal
  return (x - gx) ** 2 + (y - gy) ** 2 < GOAL_RADIUS**2


def successors(pose: tuple, drone: Drone, problem: Problem):
  """Yields (action, pose) for each command the SDK allows from `pose` whose path is clear.

  Headings come from `problem.headings`, so every search computes the same rays bit for bit.
  """
  x, y, z, k, flying = pose
  position = (x, y, z)
  if not flying:
    if drone.ray(position, UP) > problem.takeoff_height:
      yield TAKEOFF, (x, y, z + problem.takeoff_height, k, True)
    return
  drop = drone.ray(position, DOWN)
  yield LAND, (x, y, z - float(landing_drop(drop)), k, False)
  c, s = problem.headings[k]
  if drone.ray(position, (c, s, 0.0)) > STEP:
    yield FORWARD, (x + STEP * c, y + STEP * s, z, k, True)
  yield CW, (x, y, z, (k - 1) % 36, True)
  yield CCW, (x, y, z, (k + 1) % 36, True)


def reference_bfs(drone: Drone, params: SceneParams, max_nodes: int = 1_000_000):
  """Shortest command list (action indices) from the drone's pose to landing on the platform.

  Returns (path, nodes_expanded); path is None when the platform cannot be reached.
  """
  problem = make_problem(drone, params)
  start = (*problem.start, 0, problem.start_flying)
  visited = {pose_key(*start, problem)}
  queue = collections.deque([(start, ())])
  expanded = 0
  while queue and expanded < max_nodes:
    pose, path = queue.popleft()
    expanded += 1
    for action, nxt in successors(pose, drone, problem):
      if action == LAND:  # a landing ends the flight: it is the goal or a dead end
        if is_goal(nxt[0], nxt[1], problem):
          return list(path) + [LAND], expanded
        continue
      key = pose_key(*nxt, problem)
      if key not in visited:
        visited.add(key)
        queue.append((nxt, path + (action,)))
  return None, expanded

