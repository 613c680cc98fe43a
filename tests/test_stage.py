"""A Stage (one compiled model for every room) loaded with a room equals that room compiled afresh."""

import mujoco
import numpy as np
import pytest

from tello_mj.sim import scene
from tello_mj.sim.camera import Camera
from tello_mj.sim.config import CameraConfig, RoomConfig
from tello_mj.sim.drone import Drone
from tello_mj.sim.stage import Stage


@pytest.fixture(scope="module")
def stage():
  return Stage(RoomConfig())


@pytest.mark.parametrize("seed", [1, 4, 9])
def test_a_loaded_stage_is_a_fresh_compile_in_poses_rays_and_pixels(stage, seed):
  rng = np.random.default_rng(seed)
  params = scene.sample_scene(RoomConfig(), rng)
  stage.load(params)
  fresh = scene.build_spec(params).compile()
  fresh_data = mujoco.MjData(fresh)
  mujoco.mj_forward(fresh, fresh_data)
  # Every geom of the fresh model sits where the stage's geom of that name does.
  names = [fresh.geom(i).name for i in range(fresh.ngeom)]
  assert len(params.obstacles) > 0 and len(names) >= 12 + 6 * len(params.obstacles)
  for name in names:
    a, b = stage.data.geom(name), fresh_data.geom(name)
    np.testing.assert_allclose(a.xpos, b.xpos, atol=1e-12, err_msg=name)
    np.testing.assert_allclose(a.xmat, b.xmat, atol=1e-12, err_msg=name)
    np.testing.assert_array_equal(stage.model.geom(name).size, fresh.geom(name).size, err_msg=name)
  # Rays from the same poses hit at the same distances, bit for bit.
  ours, theirs = Drone(stage.model, stage.data), Drone(fresh, fresh_data)
  hits = 0
  for _ in range(200):
    position = np.array([rng.uniform(0.1, 3.2), rng.uniform(0.1, 3.2), rng.uniform(0.05, 2.4)])
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    d1, d2 = ours.ray(position, direction), theirs.ray(position, direction)
    assert d1 == d2
    hits += np.isfinite(d1)
  assert hits > 150  # inside the room almost every ray hits something
  # The camera sees the same pixels after takeoff and a turn.
  for drone in (ours, theirs):
    drone.reset(scene.start_position(params), params.start.yaw)
    drone.takeoff()
    drone.cw(40)
  with Camera(stage.model, CameraConfig()) as a, Camera(fresh, CameraConfig()) as b:
    image = a.render(stage.data)
    np.testing.assert_array_equal(image, b.render(fresh_data))
  assert image.std() > 5


def test_platform_pixels_count_what_the_camera_sees_of_the_platform():
  from conftest import make_scene

  from tello_mj import actions
  from tello_mj.sim.config import DroneConfig
  from tello_mj.sim.rig import Rig
  ahead, _, _ = make_scene()  # platform 1.5 m straight ahead
  behind, _, _ = make_scene(start=(1.0, 1.65, np.pi))
  wall = ((1.75, 1.65, 0.0, (0.2, 2.0, 2.0)),)  # a tall wall between them
  hidden, _, _ = make_scene(obstacles=wall)
  with Rig(RoomConfig(), DroneConfig(), CameraConfig()) as rig:
    counts = {}
    for name, params in (("ahead", ahead), ("behind", behind), ("hidden", hidden)):
      rig.load(params)
      rig.drone.execute(actions.TAKEOFF)  # hovering at the start, as a pilot sees it at takeoff
      counts[name] = rig.platform_pixels()
    rig.load(ahead)
    before = rig.camera.render(rig.stage.data)
    rig.platform_pixels()
    after = rig.camera.render(rig.stage.data)
  assert counts["ahead"] > 30 and counts["behind"] == 0 and counts["hidden"] == 0, counts
  np.testing.assert_array_equal(before, after)  # the platform is back where it was
