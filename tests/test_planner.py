"""Optimal paths: hand-built scenes with known answers, an empty-room sweep, the cost-to-go map
against a plain breadth-first search of its graph, and the labeller on random states."""

import math

import numpy as np
import pytest
from conftest import make_scene

from tello_mj.oracle import costmap, labeller, planner
from tello_mj.oracle.exact import exact_search
from tello_mj.sim import scene
from tello_mj.sim.config import RoomConfig
from tello_mj.sim.drone import Drone
from tello_mj.sim.stage import Stage

T, L, F, CW, CCW = range(5)
WALL = 2.0  # m: taller than anything the drone can climb over from 1 m up


def _plan(obstacles=(), start=(1.0, 1.65, 0.0), platform=(2.0, 1.65, 0.0), radius=0.10):
  """The labeller's path, checked: the same answer twice, as long as the exact search's, or None
  with a proof."""
  params, model, data = make_scene(obstacles, start=start, platform=platform)
  drone = Drone(model, data)
  path, nodes = labeller.search(drone, params, radius)
  assert labeller.search(drone, params, radius) == (path, nodes)  # deterministic
  if path is None:  # no path: a proof says so
    assert labeller.proven_unreachable(drone, params, radius)
  else:
    best, _, _ = exact_search(drone, params, radius, max_nodes=200_000)
    assert len(path) == len(best)
  return path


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


def test_half_a_metre_ahead_is_two_forwards_with_a_wide_goal_and_a_sidestep_with_a_tight_one():
  assert _plan(start=(1.65, 1.65, 0.0), platform=(2.15, 1.65, 0.0), radius=0.15) == [T, F, F, L]
  path = _plan(start=(1.65, 1.65, 0.0), platform=(2.15, 1.65, 0.0), radius=0.10)
  assert len(path) == 8 and path[0] == T and path[-1] == L  # 0.4 and 0.6 m both miss by 0.1 m


def test_a_platform_straight_behind_at_1_3_m_is_reached():
  path = _plan(start=(1.65, 1.65, 0.0), platform=(0.35, 1.65, 0.0))
  assert path.count(CW) + path.count(CCW) >= 18 and path[-1] == L


def test_a_boxed_in_drone_has_no_path_and_the_flood_fill_proves_it():
  box = [(1.0, 1.25, 0.0, (1.0, 0.1, WALL)), (1.0, 2.05, 0.0, (1.0, 0.1, WALL)),
         (0.55, 1.65, 0.0, (0.1, 0.9, WALL)), (1.45, 1.65, 0.0, (0.1, 0.9, WALL))]
  assert _plan(box) is None
  params, model, data = make_scene(box, start=(1.0, 1.65, 0.0), platform=(2.0, 1.65, 0.0))
  drone = Drone(model, data)
  assert labeller.proven_unreachable(drone, params)
  path, nodes = labeller.search(drone, params)
  assert path is None and nodes <= labeller.QUICK_NODES  # proven first: the budget is not spent
  open_box = box[:3]  # one wall gone: a way out, so no proof
  params, model, data = make_scene(open_box, start=(1.0, 1.65, 0.0), platform=(2.0, 1.65, 0.0))
  assert not labeller.proven_unreachable(Drone(model, data), params)


def test_no_placement_in_an_empty_room_is_unreachable():
  # Platform 0.5-2.3 m from a drone landed at the centre, every 0.3 m and 30 deg, headings 0 and 45.
  params, model, data = make_scene()
  drone = Drone(model, data)
  half = params.room.platform_size / 2
  searched = 0
  for d in np.arange(0.5, 2.4, 0.3):
    for bearing in range(0, 360, 30):
      x, y = 1.65 + d * math.cos(math.radians(bearing)), 1.65 + d * math.sin(math.radians(bearing))
      if not (half <= x <= 3.3 - half and half <= y <= 3.3 - half):
        continue
      for yaw in (0.0, math.radians(45)):
        placed = scene.SceneParams(room=params.room, platform=scene.Pose2D(x, y, 0.0),
                                   start=scene.Pose2D(1.65, 1.65, yaw), obstacles=())
        drone.reset(scene.start_position(placed), yaw)
        path, _ = labeller.search(drone, placed)
        assert path is not None, (d, bearing, yaw)
        # One takeoff, one landing; at least the forwards the distance needs.
        assert path[0] == T and path[-1] == L and path.count(F) >= math.ceil((d - 0.10) / 0.2 - 1e-9)
        searched += 1
  assert searched > 80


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


def _plain_cost_to_go(params, z, yaw0, radius):
  """The cost-to-go map's definition (costmap.py), one node at a time: a breadth-first search back
  from the goal cells over (cell, heading) with turns and the forwards allowed from cell centres."""
  g = costmap.MAP_CELL
  nx, ny = (math.ceil(v / g) for v in params.room.size[:2])

  def free(i, j):
    return 0 <= i < nx and 0 <= j < ny and costmap.clearance(
        params, z, np.array([(i + 0.5) * g, (j + 0.5) * g])) > scene.DRONE_RADIUS

  offsets, halves = costmap.forward_offsets(yaw0), costmap.forward_offsets(yaw0, 0.5)
  cost = np.full((nx, ny, 36), np.inf)
  queue = []
  for i in range(nx):
    for j in range(ny):
      if free(i, j) and math.hypot((i + 0.5) * g - params.platform.x, (j + 0.5) * g - params.platform.y) < radius:
        cost[i, j, :] = 1
        queue += [(i, j, a) for a in range(36)]
  while queue:
    later = []
    for i, j, a in queue:
      (di, dj), (hi, hj) = offsets[a], halves[a]
      before = [(i, j, (a + 1) % 36), (i, j, (a - 1) % 36)]
      pi, pj = i - di, j - dj  # a forward from (pi, pj) at heading a ends here
      if free(pi, pj) and free(i, j) and free(pi + hi, pj + hj):
        before.append((pi, pj, a))
      for node in before:
        if cost[node] == np.inf:
          cost[node] = cost[i, j, a] + 1
          later.append(node)
    queue = later
  return cost


def test_the_cost_to_go_map_equals_its_plain_definition():
  room = RoomConfig(size=(1.6, 1.3, 2.5))
  params = scene.SceneParams(room=room, platform=scene.Pose2D(1.2, 0.9, 0.0), start=scene.Pose2D(0.3, 0.3, 0.0),
                             obstacles=(scene.Obstacle(0.8, 0.6, 0.5, (0.2, 0.6, 1.5), 0.4),
                                        scene.Obstacle(0.3, 1.0, 0.0, (0.3, 0.3, 0.5), 0.4)))  # low: flown over
  for yaw0 in (0.0, 0.07):
    fast = costmap.cost_to_go(params, 1.0205, yaw0, 0.10)
    plain = _plain_cost_to_go(params, 1.0205, yaw0, 0.10)
    assert np.array_equal(fast, plain)
    assert np.isfinite(fast).mean() > 0.5 and fast[np.isfinite(fast)].max() > 10  # a real map


def test_free_cells_measured_in_windows_equal_the_clearance_everywhere():
  rng = np.random.default_rng(5)
  for _ in range(20):
    params = scene.sample_scene(RoomConfig(), rng)
    for cell, threshold in ((costmap.MAP_CELL, scene.DRONE_RADIUS), (costmap.FILL_CELL, 0.15)):
      for z in (0.3, 1.0):
        plain = costmap.clearance(params, z, costmap._centres(params, cell)) > threshold
        assert np.array_equal(costmap.free_cells(params, z, cell, threshold), plain)


def test_detour_rooms_are_solved_within_the_staged_budgets():
  """Test rooms (seed 0) whose detours outrun the bound and the first map-guided stage: the weighted
  stage lands each within ~1,000 nodes, with a path that flies and is at most two commands longer
  than the exact search's (35, 27 and 40 commands; bench/bench_oracle.py measures how often)."""
  from tello_mj.pipeline import flight
  stage = Stage()
  drone = Drone(stage.model, stage.data)
  for room, exact in ((294, 35), (266, 27), (264, 40)):
    params = scene.sample_scene(RoomConfig(), flight.evaluation_rng(0, room))
    stage.load(params)
    drone.reset(scene.start_position(params), params.start.yaw)
    path, nodes = labeller.search(drone, params)
    assert labeller.QUICK_NODES + labeller.STAGES[0][2] < nodes < 1_500, room  # the weighted stage ran, briefly
    assert exact <= len(path) <= exact + 2, room
    for action in path:
      assert drone.execute(action), (room, action)
    assert flight.outcome(drone, params, 0.10) == "landed_on_platform"
    drone.reset(scene.start_position(params), params.start.yaw)
    assert labeller.search(drone, params, max_nodes=500) == (None, 500)  # a budget is a budget


def test_the_labellers_paths_fly_to_the_platform_and_are_never_shorter_than_exact():
  stage = Stage()
  drone = Drone(stage.model, stage.data)
  rng = np.random.default_rng(2024)
  solved = 0
  for case in range(120):
    params = scene.sample_scene(RoomConfig(), rng)
    stage.load(params)
    _random_state(stage, drone, rng)
    fast, _ = labeller.search(drone, params)
    best, _, _ = exact_search(drone, params, max_nodes=20_000)
    if fast is None:
      assert best is None, case
      continue
    assert best is None or len(best) <= len(fast) <= len(best) + 2, case
    solved += 1
    assert fast.count(L) == 1 and fast[-1] == L and T not in fast[1:], case
    for action in fast:  # fly it with the real drone from the same pose
      assert drone.execute(action), (case, action)
    p = params.platform
    assert not drone.flying and math.hypot(drone.position[0] - p.x, drone.position[1] - p.y) < 0.10
    assert drone.position[2] == pytest.approx(params.room.platform_thickness + scene.TELLO_HALF[2])
  assert solved > 90


def test_an_optimal_set_is_every_move_whose_search_is_one_command_shorter():
  """The definition, checked move by move on random states: a is in the set exactly when the
  successor search after a, bounded at one command less than its path from here and at SET_NODES
  nodes, finds a path; and that path is never longer than the bound."""
  stage = Stage()
  drone = Drone(stage.model, stage.data)
  rng = np.random.default_rng(7)
  ties = checked = detours = 0
  for case in range(40):
    params = scene.sample_scene(RoomConfig(), rng)
    stage.load(params)
    _random_state(stage, drone, rng)
    path, _ = labeller.search(drone, params)
    if not path or not drone.flying or len(path) == 1:
      continue
    mask = labeller.optimal_set(drone, params, path)
    position, yaw = drone.position.copy(), drone.yaw
    detour = labeller.is_detour(path, planner.make_problem(drone, params))
    detours += detour
    for action, move in ((F, None), (CW, -math.radians(10)), (CCW, math.radians(10))):
      if action == F:
        if not drone.path_clear((0.2, 0.0, 0.0), position, yaw):
          assert not mask >> F & 1, case
          continue
        drone.teleport(position + 0.2 * np.array([math.cos(yaw), math.sin(yaw), 0.0]), yaw)
      else:
        drone.teleport(position, yaw + move)
      rest, _ = labeller.successor_search(drone, params, 0.10, len(path) - 1, detour)
      free, _ = labeller.search(drone, params)
      drone.teleport(position, yaw)
      assert rest is None or len(rest) <= len(path) - 1
      assert rest is None or len(free) <= len(rest)  # the bound only ever loses paths
      optimal = action == path[0] or rest is not None
      assert bool(mask >> action & 1) == optimal, (case, action)
    checked += 1
    ties += bin(mask).count("1") > 1
  assert checked > 15 and ties > 0 and detours > 0  # (a detour state's successors skip the first try)
