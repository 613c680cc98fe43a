"""Shared fixtures. MuJoCo reads MUJOCO_GL at import, so it is set here, before any test imports it."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from tello_mj.sim import scene  # noqa: E402
from tello_mj.sim.config import RoomConfig  # noqa: E402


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


_sendto = __import__("socket").socket.sendto


def _loopback_only(sock, data, *args):
  """Every datagram a test sends goes to 127.0.0.0/8: never to a real drone or another machine."""
  address = args[-1]
  if isinstance(address, tuple) and not str(address[0]).startswith("127."):
    raise AssertionError(f"a test tried to send to {address}; tests use loopback only")
  return _sendto(sock, data, *args)


@pytest.fixture(autouse=True)
def loopback_only(monkeypatch):
  import socket
  monkeypatch.setattr(socket.socket, "sendto", _loopback_only)
