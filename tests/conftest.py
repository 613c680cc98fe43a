"""Shared fixtures. MuJoCo reads MUJOCO_GL at import, so it is set here, before any test imports it."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from tello_mj import scene  # noqa: E402
from tello_mj.config import RoomConfig  # noqa: E402


def make_scene(obstacles=(), start=(1.0, 1.65, 0.0), platform=(2.5, 1.65, 0.0)):
  """A hand-built scene: obstacles as (x, y, yaw, (sx, sy, sz)) tuples, poses as (x, y, yaw)."""
  params = scene.SceneParams(
      room=RoomConfig(), platform=scene.Pose2D(*platform), start=scene.Pose2D(*start),
      obstacles=tuple(scene.Obstacle(x, y, yaw, tuple(size), 0.4) for x, y, yaw, size in obstacles))
  model = scene.build_spec(params).compile()
  return params, model, mujoco.MjData(model)


@pytest.fixture
def empty_room():
  return make_scene()


@pytest.fixture
def rng():
  return np.random.default_rng(1234)
