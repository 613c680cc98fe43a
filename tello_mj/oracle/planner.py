"""The optimal-path problem: drone poses, the commands' moves, the goal, and a lower bound.

The learning action set is 0 takeoff, 1 land, 2 forward 20 cm, 3 cw 10 deg, 4 ccw 10 deg. A pose is
(x, y, z, k, flying) with the heading yaw = start_yaw + k * 10 deg, so headings are exact integers and
every search computes bit-identical positions. A successor exists only for a command the SDK allows
whose path is clear, by the same `Drone.free_distance` ray casts that flight uses. The goal is
reached by a `land` that ends within the goal radius (horizontally) of the platform centre. Any
other landing ends the flight outside the platform (as a test flight does), so a search never
continues from a landed pose: a path may not land on an obstacle to take off again higher up
(docs/decisions.md). labeller.py searches this problem; exact.py is the reference it is measured by.
"""

import dataclasses
import math

from tello_mj.actions import CCW, CW, FORWARD, LAND, TAKEOFF
from tello_mj.actions import FORWARD_M as STEP
from tello_mj.actions import TURN_RAD as TURN
from tello_mj.sim.drone import Drone
from tello_mj.sim.scene import SceneParams, landing_drop

GOAL_RADIUS = 0.10  # default goal: a landing within this of the platform centre (m)
UP, DOWN = (0.0, 0.0, 1.0), (0.0, 0.0, -1.0)


@dataclasses.dataclass(frozen=True)
class Problem:
  """What a search needs besides ray casts: start pose, goal, and the 36 headings."""

  start: tuple[float, float, float]  # collision-box centre (m)
  start_yaw: float  # (rad)
  start_flying: bool
  goal: tuple[float, float]  # platform centre (x, y) (m)
  radius: float  # goal radius (m)
  takeoff_height: float
  headings: list  # 36 unit (cos, sin) of start_yaw + k * 10 deg
  key_offset: int  # heading key of k = 0: round(start_yaw / 10 deg)


def make_problem(drone: Drone, params: SceneParams, radius: float = GOAL_RADIUS) -> Problem:
  """The search problem from the drone's current pose in the scene `params`."""
  yaw = drone.yaw
  yaws = [yaw + k * TURN for k in range(36)]
  headings = [(math.cos(a), math.sin(a)) for a in yaws]
  return Problem(start=tuple(float(v) for v in drone.position), start_yaw=yaw,
                 start_flying=drone.flying, goal=(params.platform.x, params.platform.y), radius=radius,
                 takeoff_height=drone.config.takeoff_height, headings=headings,
                 key_offset=round(math.degrees(yaw) / 10))


def backtrack(parents: dict, node) -> list[int]:
  """The actions from the start to `node`, by `parents[node] = (parent node, action)` (start: None)."""
  path = []
  while True:
    node, action = parents[node]
    if node is None:
      return path[::-1]
    path.append(action)


def lower_bound(x: float, y: float, k: int, flying: bool, problem: Problem) -> int:
  """Admissible: at least this many commands from the pose to a landing on the goal.

  Every forward moves exactly STEP, so ceil((distance - radius) / STEP) forwards remain, then one
  `land`, and one `takeoff` for a landed drone. Turns: forwards at headings within j turns of k sum
  to a displacement inside the cone of half-angle j * 10 deg around heading k, so the drone turns at
  least ceil(alpha / 10 deg) times, alpha the angle by which the goal disk lies outside heading k.
  """
  gx, gy = problem.goal
  dx, dy = gx - x, gy - y
  d = math.hypot(dx, dy)
  if d < problem.radius:
    return 1 if flying else 2
  c, s = problem.headings[k]
  alpha = abs(math.atan2(dx * s - dy * c, dx * c + dy * s)) - math.asin(problem.radius / d)
  turns = max(0, math.ceil(alpha / TURN - 1e-9))
  return math.ceil((d - problem.radius) / STEP - 1e-9) + turns + 1 + (0 if flying else 1)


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
