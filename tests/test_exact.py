"""The exact reference for optimal paths (A* over exact poses): hand-built rooms whose answers are
known, its paths fly, and the labeller is never shorter than it."""

import math

from conftest import make_scene

from tello_mj.oracle import labeller
from tello_mj.oracle.exact import exact_search
from tello_mj.pipeline import flight
from tello_mj.sim import scene
from tello_mj.sim.config import RoomConfig
from tello_mj.sim.drone import Drone
from tello_mj.sim.stage import Stage

T, L, F, CW, CCW = range(5)


def _landed(start, platform, obstacles=()):
  params, model, data = make_scene(obstacles, start=start, platform=platform)
  drone = Drone(model, data)
  drone.reset(scene.start_position(params), params.start.yaw)
  return drone, params


def _flies_to_the_platform(drone, params, path, radius):
  drone.reset(scene.start_position(params), params.start.yaw)
  for action in path:
    assert drone.execute(action), "crashed"
  p = params.platform
  return not drone.flying and math.hypot(drone.position[0] - p.x, drone.position[1] - p.y) < radius


def test_straight_ahead_is_takeoff_forwards_land_when_the_goal_is_wide_enough():
  drone, params = _landed((1.65, 1.65, 0.0), (2.15, 1.65, 0.0))  # 0.5 m ahead
  path, _, proven = exact_search(drone, params, radius=0.15)
  assert path == [T, F, F, L] and proven  # 0.4 m flown, 0.1 m short of the centre
  # With a 0.10 m goal neither 0.4 nor 0.6 m is close enough: the shortest way sidesteps.
  path, _, _ = exact_search(drone, params, radius=0.10)
  assert len(path) == 8 and path[0] == T and path[-1] == L
  assert _flies_to_the_platform(drone, params, path, 0.10)
  drone.reset(scene.start_position(params), params.start.yaw)
  assert labeller.search(drone, params, 0.10)[0] == path  # the labeller finds the same sidestep


def test_a_platform_behind_is_reached_and_a_boxed_in_drone_is_proven_stuck():
  drone, params = _landed((1.65, 1.65, 0.0), (0.35, 1.65, 0.0))  # 1.3 m straight behind
  path, _, proven = exact_search(drone, params)
  assert proven and path.count(CW) + path.count(CCW) >= 18  # half a turn first
  assert _flies_to_the_platform(drone, params, path, 0.10)
  # Walls 0.2 m from the drone's centre on four sides: it can take off and turn, but not fly forward.
  walls = [(1.65, 1.425, 0.0, (0.5, 0.05, 2.4)), (1.65, 1.875, 0.0, (0.5, 0.05, 2.4)),
           (1.425, 1.65, 0.0, (0.05, 0.5, 2.4)), (1.875, 1.65, 0.0, (0.05, 0.5, 2.4))]
  drone, params = _landed((1.65, 1.65, 0.0), (0.5, 0.5, 0.0), walls)
  path, expanded, proven = exact_search(drone, params)
  assert path is None and proven and expanded == 1 + 36  # the landed start, then every heading
  assert labeller.search(drone, params)[0] is None and labeller.proven_unreachable(drone, params)


def test_on_random_rooms_exact_paths_fly_and_the_labeller_is_never_shorter():
  room = RoomConfig()
  stage = Stage(room)
  drone = Drone(stage.model, stage.data)
  compared = 0
  for k in range(12):
    params = scene.sample_scene(room, flight.evaluation_rng(0, k))
    stage.load(params)
    drone.reset(scene.start_position(params), params.start.yaw)
    best, _, proven = exact_search(drone, params, max_nodes=50_000)
    if best is None:
      continue
    compared += 1
    assert proven and best[0] == T and best[-1] == L
    assert _flies_to_the_platform(drone, params, best, 0.10)
    drone.reset(scene.start_position(params), params.start.yaw)
    fast, _ = labeller.search(drone, params)
    assert len(best) <= len(fast) <= len(best) + 1
  assert compared >= 8


def test_the_exact_search_starts_from_a_flying_pose_too():
  drone, params = _landed((1.0, 1.65, 0.0), (2.45, 1.65, 0.0))
  drone.takeoff()
  path, _, _ = exact_search(drone, params)
  assert path == [F] * 7 + [L]  # 1.4 m: 0.05 m from the centre
