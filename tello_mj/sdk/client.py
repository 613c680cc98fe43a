"""Clients of the Tello SDK: a DJITelloPy helper, and the small client `fly --real` uses.

The real Tello listens on 192.168.10.1:8889; `tello-mj serve` on 127.0.0.1 and any port. Nothing
here has a default address: callers pass one, and only `fly --real` passes the real drone's.
"""

import os
import socket
import threading
import time

import cv2
import numpy as np

REAL_TELLO_IP = "192.168.10.1"
# FFmpeg's default probing buffers ~5 s of a live stream before the first frame; these keep the
# first frame under a second and every frame current (override with the same variable).
CAPTURE_OPTIONS = "probesize;65536|analyzeduration;500000|fflags;nobuffer"
CLOSE_WAIT_S = 0.5  # a running stream's next frame comes within 1/15 s


def use_simulator(tello, host: str = "127.0.0.1", port: int = 9889):
  """Points a DJITelloPy `Tello` at `tello-mj serve --port PORT` and returns it.

  DJITelloPy binds port 8889 on this host for replies, so a server here listens elsewhere:

      tello = use_simulator(Tello("127.0.0.1"))    # then tello.connect(), tello.takeoff(), ...
  """
  tello.address = (host, port)
  return tello


class TelloError(RuntimeError):
  """The drone refused a command, or did not answer in time."""


class TelloClient:
  """Commands over UDP, one at a time, each waiting for its reply. A context manager.

  Args:
    address: (ip, port) of the drone or of `tello-mj serve`.
    timeout: seconds to wait for a reply (the real drone can take several for a long move).
    local_port: port to send from and hear replies on (0: any free one).
  """

  def __init__(self, address: tuple[str, int], timeout: float = 10.0, local_port: int = 0):
    self.address, self.timeout = (socket.gethostbyname(address[0]), address[1]), timeout
    self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    # The drone answers to the sender's port (0: any free one), on the interface that reaches it only.
    self.sock.bind((local_address(self.address), local_port))
    self.lock = threading.Lock()  # the kill switch may send from another thread

  def close(self) -> None:
    self.sock.close()

  def __enter__(self) -> "TelloClient":
    return self

  def __exit__(self, *exc) -> None:
    self.close()

  def send(self, command: str, timeout: float | None = None) -> str:
    """The reply to `command`; TelloError when none arrives within the timeout."""
    with self.lock:
      self._drain()
      self.sock.sendto(command.encode("ascii"), self.address)
      wait = self.timeout if timeout is None else timeout
      deadline = time.monotonic() + wait
      while True:  # a datagram from anyone but the drone is not its reply
        self.sock.settimeout(max(deadline - time.monotonic(), 1e-3))
        try:
          reply, sender = self.sock.recvfrom(1024)
        except socket.timeout:
          raise TelloError(f"no reply to {command!r} within {wait:.0f} s") from None
        if sender == self.address:
          break
    return reply.decode("ascii", "replace").strip()

  def command(self, command: str, timeout: float | None = None) -> str:
    """Sends a command that must answer `ok`; TelloError otherwise."""
    reply = self.send(command, timeout)
    if reply.lower() != "ok":
      raise TelloError(f"{command!r} -> {reply!r}")
    return reply

  def _drain(self) -> None:
    """Drops late replies to earlier commands, so each reply matches its command."""
    self.sock.setblocking(False)
    try:
      while True:
        self.sock.recvfrom(1024)
    except (BlockingIOError, OSError):
      pass
    finally:
      self.sock.setblocking(True)


def local_address(address: tuple[str, int]) -> str:
  """This machine's address on the route to `address` (127.0.0.1 for a loopback one): the only one
  a socket talking to it needs to listen on. "" (every interface) where there is no route. Finding
  it sends nothing (a UDP socket's connect only asks the routing table)."""
  with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
    try:
      probe.connect(address)
      return probe.getsockname()[0]
    except OSError:
      return ""


class VideoReader:
  """The drone's video (H.264 from a real Tello, MJPEG from `tello-mj serve`) read by OpenCV's FFmpeg
  capture in a background thread; `latest()` gives the newest frame. A context manager."""

  def __init__(self, port: int = 11111, bind: str = "0.0.0.0"):
    os.environ.setdefault("OPENCV_FFMPEG_CAPTURE_OPTIONS", CAPTURE_OPTIONS)
    self.url = f"udp://@{bind}:{port}"
    self.frame, self.count = None, 0
    self._stop = threading.Event()
    self._error = None
    self._cond = threading.Condition()
    self._thread = threading.Thread(target=self._run, daemon=True)
    self._thread.start()

  def _run(self) -> None:
    capture = cv2.VideoCapture(self.url, cv2.CAP_FFMPEG)
    if not capture.isOpened():
      self._error = f"cannot open the video stream {self.url}"
      return
    try:
      while not self._stop.is_set():
        ok, frame = capture.read()
        if not ok:
          time.sleep(0.01)
          continue
        with self._cond:
          self.frame, self.count = frame, self.count + 1
          self._cond.notify_all()
    finally:
      capture.release()

  def wait(self, after: int = 0, timeout: float = 5.0) -> tuple[np.ndarray, int]:
    """(frame, count) of a frame newer than frame number `after`; TelloError after `timeout`."""
    deadline = time.monotonic() + timeout
    with self._cond:
      while self.count <= after:
        left = deadline - time.monotonic()
        if left <= 0 or self._error:
          raise TelloError(self._error or f"no video frame within {timeout:.0f} s")
        self._cond.wait(left)
      return self.frame, self.count

  def close(self) -> None:
    """Stops the reader. A read blocked on a stream that has stopped is not waited for past
    CLOSE_WAIT_S: the thread, a daemon, releases the capture (and its port) when the read returns."""
    self._stop.set()
    self._thread.join(timeout=CLOSE_WAIT_S)

  def __enter__(self) -> "VideoReader":
    return self

  def __exit__(self, *exc) -> None:
    self.close()
