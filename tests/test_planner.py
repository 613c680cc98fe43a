"""Optimal paths: hand-built scenes with known answers, and the fast labeller against the reference."""

import math

import numpy as np
import pytest
from conftest import make_scene

from tello_mj.oracle import labeller, planner
from tello_mj.sim import scene
from tello_mj.sim.config import RoomConfig
from tello_mj.sim.drone import Drone
from tello_mj.sim.stage import Stage

T, L, F, CW, CCW = range(5)
WALL = 2.0  # m: taller than anything the drone can climb over from 1 m up


def _plan(obstacles=(), start=(1.0, 1.65, 0.0), platform=(2.0, 1.65, 0.0)):
  params, model, data = make_scene(obstacles, start=start, platform=platform)
  drone = Drone(model, data)
  ref, ref_nodes = planner.reference_bfs(drone, params)
  fast, fast_nodes = labeller.fast_bfs(drone, params)
  assert (ref, ref_nodes) == (fast, fast_nodes)
  return ref


def test_platform_straight_ahead_one_metre():
  assert _plan() == [T, F, F, F, F, F, L]


def test_platform_behind_turns_then_flies():
  path = _plan(start=(2.0, 1.65, 0.0), platform=(1.0, 1.65, 0.0))
  assert path[0] == T and path[-1] == L and path.count(F) == 5
  assert path.count(CW) + path.count(CCW) == 18  # 180 degrees in 10 degree turns


def test_a_wall_forces_a_longer_detour():
  wall = [(1.5, 1.65, 0.0, (0.1, 1.6, WALL))]
  path = _plan(wall)
  assert path is not None and len(path) > 7 and path[-1] == L


def test_a_boxed_in_drone_has_no_path():
  box = [(1.0, 1.25, 0.0, (1.0, 0.1, WALL)), (1.0, 2.05, 0.0, (1.0, 0.1, WALL)),
         (0.55, 1.65, 0.0, (0.1, 0.9, WALL)), (1.45, 1.65, 0.0, (0.1, 0.9, WALL))]
  assert _plan(box) is None


def test_a_landing_ends_the_flight_so_no_path_hops_over_a_wall_from_a_table():
  # A 1.3 m wall across the room is too tall to cross from 1 m up; taking off again from the top of
  # a 0.75 m table would clear it, but a landing outside the platform ends a flight.
  wall = (1.6, 1.65, 0.0, (0.1, 3.3, 1.3))
  table = (1.1, 1.65, 0.0, (0.6, 0.6, 0.75))
  assert _plan([wall, table], start=(0.5, 1.65, 0.0), platform=(2.5, 1.65, 0.0)) is None
  lower = (1.6, 1.65, 0.0, (0.1, 3.3, 0.8))  # a wall the drone can fly over: a path again
  assert _plan([lower, table], start=(0.5, 1.65, 0.0), platform=(2.5, 1.65, 0.0)) is not None


def test_optimal_sets_on_hand_built_scenes():
  def mask(start, platform, fly=True, hover=None):
    params, model, data = make_scene(start=start, platform=platform)
    drone = Drone(model, data)
    drone.reset(scene.start_position(params), params.start.yaw)
    if hover is not None:
      drone.hover_at(hover, 0.0)
    elif fly:
      drone.takeoff()
    bits = labeller.optimal_set(drone, params)
    return {a for a in range(5) if bits >> a & 1}

  assert mask((1.0, 1.65, 0.0), (2.0, 1.65, 0.0)) == {F}  # straight ahead
  assert mask((2.0, 1.65, 0.0), (1.0, 1.65, 0.0)) == {CW, CCW}  # behind: either way round
  assert mask((1.0, 1.65, 0.0), (2.0, 1.65, 0.0), fly=False) == {T}  # landed: take off
  assert mask((1.0, 1.65, 0.0), (2.0, 1.65, 0.0), hover=(2.0, 1.65, 1.0)) == {L}  # above it: land
  assert mask((1.0, 1.65, 0.0), (1.0, 2.65, 0.0)) == {CCW}  # to the left (+y): turn left
  params, model, data = make_scene(start=(1.0, 1.65, 0.0), platform=(2.0, 1.65, 0.0))
  drone = Drone(model, data)
  drone.reset(scene.start_position(params), params.start.yaw)
  drone.takeoff()
  before = (drone.position.copy(), drone.yaw)
  labeller.optimal_set(drone, params)
  assert np.array_equal(drone.position, before[0]) and drone.yaw == before[1]  # probes leave no trace


def _random_state(stage: Stage, drone: Drone, rng) -> None:
  """Half the time the landed start, else a random free flying pose."""
  params = stage.params
  if rng.random() < 0.5:
    drone.reset(scene.start_position(params), params.start.yaw)
    return
  while True:
    x, y = rng.uniform(0.1, 3.2, 2)
    position = (x, y, rng.uniform(0.1, 2.4))
    if scene.is_free(params, position):
      drone.hover_at(position, rng.uniform(0, 2 * math.pi))
      return


def test_fast_equals_reference_and_its_paths_land_on_the_platform():
  stage = Stage()
  drone = Drone(stage.model, stage.data)
  rng = np.random.default_rng(2024)
  solved = 0
  for case in range(200):
    params = scene.sample_scene(RoomConfig(), rng)
    stage.load(params)
    _random_state(stage, drone, rng)
    ref, ref_nodes = planner.reference_bfs(drone, params)
    fast, fast_nodes = labeller.fast_bfs(drone, params)
    assert fast == ref and fast_nodes == ref_nodes, case
    if fast is None:
      continue
    solved += 1
    assert fast.count(L) == 1 and fast[-1] == L and T not in fast[1:], case
    for action in fast:  # fly it with the real drone from the same pose
      assert drone.execute(action), (case, action)
    p = params.platform
    assert not drone.flying and math.hypot(drone.position[0] - p.x, drone.position[1] - p.y) < 0.10
    assert drone.position[2] == pytest.approx(params.room.platform_thickness + scene.TELLO_HALF[2])
  assert solved > 150
