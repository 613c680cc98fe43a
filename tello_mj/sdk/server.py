"""`tello-mj serve`: the simulated Tello behind the SDK's UDP ports.

Commands arrive on the command port (8889 on a real Tello; configurable, because a DJITelloPy
client on the same host binds 8889 itself) and are answered to their sender. State packets go to
the last sender's host on port 8890, ten times a second. After `streamon`, camera frames go to port
11111: the real drone sends H.264, which OpenCV's wheels cannot encode (they carry no software
H.264 encoder), so the simulator sends one JPEG per datagram (MJPEG) that OpenCV's FFmpeg capture
reads (tello_mj.sdk.client.VideoReader). One thread does everything: in the velocity implementation a
move runs in real time and keeps the state packets and video flowing from the step hook.
"""

import dataclasses
import errno
import pathlib
import select
import socket
import sys
import time

import cv2

from tello_mj.sdk.protocol import Session

VIDEO_SIZE = (320, 240)  # width, height of streamed and recorded frames
STATE_HZ = 10.0
VIDEO_FPS = 15.0
TICK_S = 0.02  # rc sticks and the clock advance at least this often
H264_NOTE = ("video: OpenCV here cannot encode H.264 (its wheels carry no software encoder), so the "
             "simulator streams MJPEG (one JPEG per datagram) to port 11111; tello_mj.sdk.client reads it")


def make_session(scene_arg: str, velocity: bool = False, preset: str = "front", size=VIDEO_SIZE):
  """(Session, Camera, description) for `serve --scene SEED|DIR`; raises ValueError for a bad one."""
  import numpy as np

  from tello_mj.sim import scene
  from tello_mj.sim.camera import Camera
  from tello_mj.sim.config import CameraConfig, DroneConfig, RoomConfig
  from tello_mj.sim.drone import Drone
  from tello_mj.sim.stage import Stage
  if scene_arg.isdigit():
    params = scene.sample_scene(RoomConfig(), np.random.default_rng(int(scene_arg)))
    described = f"scene seed {scene_arg}"
  else:
    path = pathlib.Path(scene_arg)
    path = path / "scene.json" if path.is_dir() else path
    if not path.exists():
      raise ValueError(f"--scene {scene_arg}: neither a seed nor a gen-scene directory")
    params = scene.load_scene(path)
    described = f"scene {path}"
  stage = Stage(params.room)  # (a Stage, so a scene file's look renders too)
  stage.load(params)
  drone = Drone(stage.model, stage.data, DroneConfig(mode="velocity" if velocity else "simple"))
  drone.reset(scene.start_position(params), params.start.yaw)
  camera = Camera(stage.model, CameraConfig(preset=preset, width=size[0], height=size[1]))
  camera.set_look(params.appearance)
  return Session(drone), camera, described


@dataclasses.dataclass(frozen=True)
class ServerConfig:
  host: str = "127.0.0.1"
  port: int = 8889
  state_port: int = 8890
  video_port: int = 11111
  record: pathlib.Path | None = None  # mp4 of what the camera saw
  verbose: bool = False  # print every command and reply


class Server:
  """Use as a context manager; `serve(stop)` runs until `stop.is_set()`.

  Args:
    session: the SDK session (drone and protocol).
    camera: a Camera on the drone's model for streaming and recording, or None.
  """

  def __init__(self, session: Session, config: ServerConfig = ServerConfig(), camera=None, log=None):
    self.session, self.config, self.camera = session, config, camera
    self.log = log if log is not None else (lambda line: print(line, file=sys.stderr, flush=True))
    self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
      self.sock.bind((config.host, config.port))
    except OSError as e:
      self.sock.close()
      if isinstance(e, socket.gaierror) or e.errno == errno.EADDRNOTAVAIL:
        raise OSError(f"cannot bind --host {config.host}: not an address of this machine "
                      f"({e.strerror or e}); use 127.0.0.1, or an address `ip addr` lists") from None
      raise OSError(f"cannot bind {config.host}:{config.port} for commands ({e.strerror or e}); "
                    "is another server or a DJITelloPy client using it? Try --port 9889") from None
    self.out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    self.out.bind((self.sock.getsockname()[0], 0))  # (unbound, its first send would listen on every interface)
    self.client = None  # (host, port) of the last sender
    self.datagrams = 0
    self.state_packets = 0
    self._next_state = 0.0
    self._next_frame = 0.0
    self._writer = None
    self._pace = (0.0, 0.0)  # (wall, sim) time when the current command started
    self._noted_video = False
    session.drone.on_step = self._on_step

  @property
  def address(self) -> tuple[str, int]:
    return self.sock.getsockname()

  def close(self) -> None:
    self.sock.close()
    self.out.close()
    if self._writer is not None:
      self._writer.release()
      self._writer = None

  def __enter__(self) -> "Server":
    return self

  def __exit__(self, *exc) -> None:
    self.close()

  # ---------------------------------------------------------------------------------------------

  def serve(self, stop) -> None:
    """Answers datagrams and sends state and video until `stop` (a threading.Event) is set."""
    while not stop.is_set():
      self.step(TICK_S)

  def step(self, timeout: float) -> None:
    """Waits up to `timeout` s for one datagram, answers it, and sends what is due."""
    now = time.monotonic()
    wait = max(0.0, min(timeout, self._next_state - now if self.client else timeout))
    ready, _, _ = select.select([self.sock], [], [], wait)
    if ready:
      try:
        data, sender = self.sock.recvfrom(65535)
      except OSError:  # e.g. ICMP port unreachable from an earlier send on some systems
        data = None
      if data is not None:
        self._answer(data, sender)
    self.session.tick()
    self._periodic()

  def _answer(self, data: bytes, sender) -> None:
    self.datagrams += 1
    self.client = sender
    drone = self.session.drone
    self._pace = (time.monotonic(), drone.data.time)
    was_streaming = self.session.streaming
    reply = self.session.handle(data)
    for note in self.session.log:
      self.log(note)
    self.session.log.clear()
    if self.session.streaming and not was_streaming and not self._noted_video:
      self.log(H264_NOTE)
      self._noted_video = True
    if self.config.verbose:
      self.log(f"{sender[0]}:{sender[1]} {data[:80]!r} -> {reply!r}")
    if reply is not None:
      self.sock.sendto(reply.encode("ascii"), sender)

  def _on_step(self, data) -> None:
    """After each simulation step of a velocity-mode move: keep real time, send what is due."""
    wall0, sim0 = self._pace
    ahead = (data.time - sim0) - (time.monotonic() - wall0)
    if ahead > 0.001:
      time.sleep(ahead)
    self._periodic()

  def _periodic(self) -> None:
    now = time.monotonic()
    if self.client is not None and now >= self._next_state:
      self._next_state = max(self._next_state + 1.0 / STATE_HZ, now - 0.5 / STATE_HZ)
      self._send(self.session.state().encode("ascii"), self.config.state_port)
      self.state_packets += 1
    want_video = self.camera is not None and (self.config.record or
                                              (self.session.streaming and self.client is not None))
    if want_video and now >= self._next_frame:
      self._next_frame = max(self._next_frame + 1.0 / VIDEO_FPS, now - 0.5 / VIDEO_FPS)
      self._frame()

  def _frame(self) -> None:
    rgb = self.camera.render_rgb(self.session.drone.data)
    bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    if self.config.record:
      if self._writer is None:
        self._writer = cv2.VideoWriter(str(self.config.record), cv2.VideoWriter_fourcc(*"mp4v"),
                                       VIDEO_FPS, (bgr.shape[1], bgr.shape[0]))
        if not self._writer.isOpened():
          raise OSError(f"OpenCV cannot write an mp4 video to {self.config.record}")
      self._writer.write(bgr)
    if self.session.streaming and self.client is not None:
      ok, jpeg = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, 80])
      if ok and len(jpeg) < 65000:
        self._send(jpeg.tobytes(), self.config.video_port)

  def _send(self, payload: bytes, port: int) -> None:
    try:
      self.out.sendto(payload, (self.client[0], port))
    except OSError:  # nobody listening, or the network went away: the real drone does not care
      pass
