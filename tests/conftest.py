"""Shared fixtures. MuJoCo reads MUJOCO_GL at import, so it is set here, before any test imports it."""

import contextlib
import os
import socket
import threading

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("TELLO_MJ_COMPILE_CACHE", "off")  # training's compiled code stays out of ~/.cache
# Most of the suite's time is XLA compiling each test's shapes: its LLVM optimisation level 1 (the
# default 3) compiles faster and leaves the results within every test's tolerance, the flight loop's
# recorded digests included (docs/decisions.md, "The suite runs in two processes").
os.environ.setdefault("XLA_FLAGS", "--xla_backend_optimization_level=1")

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


def free_port() -> int:
  with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
    s.bind(("127.0.0.1", 0))
    return s.getsockname()[1]


@contextlib.contextmanager
def served(session, video_port):
  """A Tello SDK session behind a UDP server (any free port; video to `video_port`) in a thread,
  which owns the camera's GL context; yields the server's address."""
  stop, up, box = threading.Event(), threading.Event(), {}

  def serve():
    from tello_mj.sdk import server
    from tello_mj.sim.camera import Camera
    from tello_mj.sim.config import CameraConfig
    with Camera(session.drone.model, CameraConfig(preset="front", width=320, height=240)) as camera, \
         server.Server(session, server.ServerConfig(port=0, video_port=video_port), camera=camera,
                       log=lambda line: None) as srv:
      box["address"] = srv.address
      up.set()
      srv.serve(stop)

  thread = threading.Thread(target=serve, daemon=True)
  thread.start()
  assert up.wait(30)
  try:
    yield box["address"]
  finally:
    stop.set()
    thread.join(timeout=5)


def config_file(path, **fields) -> str:
  """A --config file (JSON) of config `fields` at `path`; the path as a command-line argument."""
  import json
  path.write_text(json.dumps(fields))
  return str(path)


class Stopped(Exception):
  """Raised by `stop_at` in place of the call it stands for."""


def stop_at(monkeypatch, owner, name: str) -> list:
  """Replaces `owner.name` (e.g. train.fit) by a stand-in that records its first argument (the
  config a command built) and raises Stopped, so a test sees the config without the work."""
  seen = []

  def stand_in(first, *args, **kwargs):
    seen.append(first)
    raise Stopped

  monkeypatch.setattr(owner, name, stand_in)
  return seen
