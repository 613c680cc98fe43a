"""Tello commands: SDK rules, exact moves, crashes, landing, and the velocity implementation."""

import math

import mujoco
import numpy as np
import pytest
from conftest import make_scene

from tello_mj.sim import scene
from tello_mj.sim.config import DroneConfig
from tello_mj.sim.drone import CommandError, Drone

HALF_Z = scene.TELLO_HALF[2]


def _flying(obstacles=(), start=(1.0, 1.65, 0.0), config=DroneConfig(), **kw):
  _, model, data = make_scene(obstacles, start=start)
  drone = Drone(model, data, config, **kw)
  assert drone.takeoff()
  return drone


def test_takeoff_rises_to_takeoff_height_and_sensors_follow():
  drone = _flying(start=(1.0, 1.0, 0.3))
  np.testing.assert_allclose(drone.position, [1.0, 1.0, HALF_Z + 1.0])
  assert drone.get_height() == 100 and drone.get_tof() == 100 and drone.n_commands == 1
  assert drone.forward(75)
  assert drone.get_height() == 100 and drone.get_tof() == 125 and drone.n_commands == 2
  np.testing.assert_allclose(drone.sensors(), [1.0, 1.25, 2.0], rtol=1e-6)


def test_forward_20_moves_exactly_along_the_heading():
  drone = _flying(start=(1.2, 1.4, 0.7))
  before = drone.position.copy()
  assert drone.forward(20)
  np.testing.assert_allclose(drone.position - before, [0.2 * math.cos(0.7), 0.2 * math.sin(0.7), 0],
                             atol=1e-12)
  assert math.isclose(drone.yaw, 0.7, abs_tol=1e-12)


def test_each_move_goes_along_its_body_axis():
  drone = _flying(start=(1.65, 1.65, math.pi / 2))  # facing +y
  for name, expected in [("back", [0, -0.3, 0]), ("left", [-0.3, 0, 0]), ("right", [0.3, 0, 0]),
                         ("up", [0, 0, 0.3]), ("down", [0, 0, -0.3]), ("forward", [0, 0.3, 0])]:
    before = drone.position.copy()
    assert drone.move(name, 30)
    np.testing.assert_allclose(drone.position - before, expected, atol=1e-12, err_msg=name)


def test_cw_turns_negative_and_ccw_positive():
  drone = _flying(start=(1.0, 1.0, 0.0))
  position = drone.position.copy()
  drone.cw(10)
  assert math.isclose(drone.yaw, math.radians(-10), abs_tol=1e-12)
  drone.ccw(40)
  assert math.isclose(drone.yaw, math.radians(30), abs_tol=1e-12)
  np.testing.assert_array_equal(drone.position, position)


def test_forward_into_a_wall_crashes_at_the_wall():
  drone = _flying(start=(3.0, 1.65, 0.0))  # facing the east wall, 0.3 m away
  assert drone.forward(100) is False
  assert drone.crashed and not drone.flying
  radius = math.hypot(*scene.TELLO_HALF[:2])
  assert math.isclose(drone.position[0], 3.3 - radius, abs_tol=1e-6)
  with pytest.raises(CommandError, match="crashed"):
    drone.cw(10)


def test_forward_into_an_obstacle_crashes():
  drone = _flying([(1.6, 1.65, 0.0, (0.2, 0.6, 1.5))], start=(1.0, 1.65, 0.0))
  assert drone.forward(20)  # 0.2 m of 0.43 m free
  assert drone.forward(50) is False and drone.crashed


def test_a_thin_pole_between_box_rays_is_still_hit():
  # A 1 cm pole 2.3 cm off the centre line passes between the 3x3 face rays of the box.
  drone = _flying([(1.5, 1.65 + 0.023, 0.0, (0.01, 0.01, 2.0))], start=(1.0, 1.65, 0.0))
  assert drone.box_path_clear([0.5, 0, 0])
  assert not drone.path_clear([0.5, 0, 0])


def test_path_clear_is_at_least_as_strict_as_box_rays(rng):
  blocked_by_box = 0
  for seed in range(20):
    params = scene.sample_scene(scene.RoomConfig(), np.random.default_rng(seed), 10)
    model = scene.build_spec(params).compile()
    drone = Drone(model, mujoco.MjData(model))
    drone.takeoff()
    for _ in range(50):
      move = rng.normal(size=3) * rng.uniform(0.2, 2.0)
      if not drone.box_path_clear(move):
        blocked_by_box += 1
        assert not drone.path_clear(move)
  assert blocked_by_box > 50  # the check above was exercised


def test_sdk_refuses_invalid_commands():
  _, model, data = make_scene()
  drone = Drone(model, data)
  with pytest.raises(CommandError, match="take off first"):
    drone.forward(20)
  with pytest.raises(CommandError, match="take off first"):
    drone.land()
  drone.takeoff()
  with pytest.raises(CommandError, match="already flying"):
    drone.takeoff()
  for bad in (19, 501, 20.5, True, "20"):
    with pytest.raises(CommandError):
      drone.forward(bad)
  for bad in (0, 361):
    with pytest.raises(CommandError):
      drone.cw(bad)
  with pytest.raises(CommandError, match="unknown move"):
    drone.move("sideways", 20)
  assert drone.n_commands == 1  # refused commands are not counted


def test_land_rests_on_the_floor_and_on_an_obstacle_top():
  drone = _flying([(1.5, 1.65, 0.4, (0.5, 0.5, 0.6))], start=(1.0, 1.65, 0.0))
  assert drone.land()
  assert math.isclose(drone.position[2], HALF_Z, abs_tol=1e-9) and not drone.flying
  drone.takeoff()
  drone.forward(50)  # now above the obstacle
  assert drone.land()
  assert math.isclose(drone.position[2], 0.6 + HALF_Z, abs_tol=1e-9)
  assert drone.get_height() == 60 and not drone.crashed  # above the last takeoff point


def test_land_on_the_platform():
  _, model, data = make_scene(start=(2.0, 1.65, 0.0), platform=(2.5, 1.65, 0.0))
  drone = Drone(model, data)
  drone.takeoff()
  drone.forward(50)
  drone.land()
  assert math.isclose(drone.position[2], scene.RoomConfig().platform_thickness + HALF_Z, abs_tol=1e-9)


def test_takeoff_under_an_overhang_is_blocked_by_the_ceiling():
  _, model, data = make_scene([(1.5, 1.65, 0.0, (0.5, 0.5, 1.9))], start=(1.0, 1.65, 0.0))
  drone = Drone(model, data)
  drone.takeoff()
  assert drone.up(100) and drone.forward(50)
  drone.land()  # on the 1.9 m block: 1 m up would hit the 2.5 m ceiling
  assert drone.takeoff() is False and drone.crashed


def test_velocity_ends_at_the_simple_pose_within_limits():
  commands = [("takeoff",), ("forward", 120), ("cw", 90), ("forward", 35), ("up", 20), ("ccw", 45),
              ("left", 30), ("land",)]
  poses = {}
  for mode in ("simple", "velocity"):
    trace = []
    config = DroneConfig(mode=mode)
    _, model, data = make_scene(start=(0.6, 0.8, 0.2))
    drone = Drone(model, data, config, on_step=lambda d: trace.append((d.time, d.mocap_pos[0].copy(),
                                                                       d.mocap_quat[0].copy())))
    for name, *arg in commands:
      assert getattr(drone, name)(*arg)
    poses[mode] = (drone.position.copy(), drone.yaw)
    if mode == "velocity":
      times = np.array([t for t, _, _ in trace])
      positions = np.array([p for _, p, _ in trace])
      yaws = np.unwrap([2 * math.atan2(q[3], q[0]) for _, _, q in trace])
      dt = model.opt.timestep
      assert np.allclose(np.diff(times), dt)
      speed = np.linalg.norm(np.diff(positions, axis=0), axis=1) / dt
      assert speed.max() <= config.max_speed + 1e-9 and speed.max() > 0.99 * config.max_speed
      assert np.abs(np.diff(yaws)).max() / dt <= config.max_yaw_rate + 1e-9
    else:
      assert trace == []  # simple mode teleports: no simulation steps
  np.testing.assert_allclose(poses["simple"][0], poses["velocity"][0], atol=1e-9)
  assert math.isclose(poses["simple"][1], poses["velocity"][1], abs_tol=1e-9)


def test_execute_uses_the_learning_action_set():
  _, model, data = make_scene(start=(1.0, 1.0, 0.0))
  drone = Drone(model, data)
  assert drone.execute(0) and drone.flying
  drone.execute(2)
  np.testing.assert_allclose(drone.position[:2], [1.2, 1.0], atol=1e-12)
  drone.execute(3)
  assert math.isclose(drone.yaw, math.radians(-10), abs_tol=1e-12)
  drone.execute(4)
  drone.execute(1)
  assert not drone.flying and drone.n_commands == 5
