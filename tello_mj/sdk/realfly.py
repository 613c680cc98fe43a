"""`tello-mj fly --real`: a trained policy flies a Tello (or `tello-mj serve`) over the SDK.

Video from the drone's stream, the simulator's preprocessing (grey, resized to the model's input),
one command at a time, each reply checked. Safety: a kill switch (Enter or Ctrl-C: land before the
next command; a second press: `emergency`, motors off at once), a command limit, a battery floor,
and a reply timeout that lands the drone.
"""

import contextlib
import dataclasses
import math
import signal
import socket
import sys
import threading

import cv2
import numpy as np

from tello_mj import actions
from tello_mj.sdk.client import TelloClient, TelloError, VideoReader, local_address


@dataclasses.dataclass(frozen=True)
class RealFlightConfig:
  address: tuple[str, int]
  video_port: int = 11111
  local_port: int = 0  # where replies arrive (0: any free port)
  max_commands: int = 100
  battery_floor: int = 20  # %: no takeoff below it, and a landing when it is reached
  reply_timeout: float = 10.0  # s without a reply -> land
  frame_timeout: float = 5.0  # s without a new video frame -> land


class KillSwitch:
  """Counts presses of Enter (a line on stdin) and Ctrl-C. The first asks for a landing before the
  next command; the second sends `emergency` at once, from its own socket (the flight loop may be
  waiting for a reply)."""

  def __init__(self, address: tuple[str, int], stdin=None, log=print):
    self.address, self.log = address, log
    self.presses = 0
    self._lock = threading.Lock()
    stdin = sys.stdin if stdin is None else stdin
    threading.Thread(target=self._read, args=(stdin,), daemon=True).start()
    self._old = None
    if threading.current_thread() is threading.main_thread():
      self._old = signal.signal(signal.SIGINT, lambda *_: self.press("Ctrl-C"))

  def _read(self, stdin) -> None:
    try:
      for _ in stdin:
        self.press("Enter")
    except (OSError, ValueError):  # stdin closed
      pass

  def press(self, source: str) -> None:
    with self._lock:
      self.presses += 1
      n = self.presses
    if n == 1:
      self.log(f"kill switch ({source}): landing before the next command; press again for emergency")
    elif n == 2:
      self.log(f"kill switch ({source}): EMERGENCY, motors off")
      self.emergency()

  def emergency(self) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
      s.sendto(b"emergency", self.address)

  def close(self) -> None:
    if self._old is not None:
      signal.signal(signal.SIGINT, self._old)


def preprocess(frame: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
  """A BGR video frame as the model's input: grey, resized to shape (H, W), uint8."""
  grey = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) if frame.ndim == 3 else frame
  return cv2.resize(grey, (shape[1], shape[0]), interpolation=cv2.INTER_AREA)


def _read_int(drone: TelloClient, query: str) -> int:
  reply = drone.send(query)
  try:
    return int(reply)
  except ValueError:
    raise TelloError(f"{query!r} -> {reply!r}, not a number") from None


def fly(policy, image_shape, config: RealFlightConfig, kill: KillSwitch, log=print) -> dict:
  """Flies until the policy lands, the kill switch, the command limit, the battery or a timeout.

  Returns {"commands", "landed", "reason"}. `policy(image, sensors, prev_commands) -> action`, one
  call per command; a policy with memory (a `reset()` method, e.g. train_jax.policy.Policy) is
  reset first and carries its state through the flight.
  Sensors are what the simulator gives the model: height above takeoff from `height?`, distance
  from takeoff by dead reckoning of the commands that answered ok, commands since takeoff.
  """
  flying, sent, reason = False, 0, "the command limit"
  if hasattr(policy, "reset"):
    policy.reset()
  bind = local_address(config.address) or "0.0.0.0"  # the video arrives on the drone's interface only
  with TelloClient(config.address, timeout=config.reply_timeout, local_port=config.local_port) as drone, \
       contextlib.ExitStack() as stack:
    try:
      drone.command("command")
      battery = _read_int(drone, "battery?")
      if battery < config.battery_floor:
        raise TelloError(f"battery {battery}% is below the floor of {config.battery_floor}%; charge it")
      # The video port is bound only for a flight that will happen: a reader waiting for a stream
      # that never starts keeps FFmpeg's open (and the port) busy.
      video = stack.enter_context(VideoReader(config.video_port, bind=bind))
      drone.command("streamon")
      _, frame_id = video.wait(0, timeout=15.0)
      log(f"connected: battery {battery}%, video on; press Enter or Ctrl-C to land")
      prev, n_commands, xy, heading = actions.first_previous(0), 0, np.zeros(2), 0.0
      for step in range(config.max_commands):
        if kill.presses:
          reason = "the kill switch"
          break
        frame, frame_id = video.wait(frame_id, timeout=config.frame_timeout)
        height = _read_int(drone, "height?") / 100 if flying else 0.0
        sensors = np.array([height, math.hypot(*xy, height), n_commands], np.float32)
        action = int(policy(preprocess(frame, image_shape), sensors, np.array(prev)))
        if kill.presses:
          reason = "the kill switch"
          break
        reply = drone.send(actions.sdk_command(action))
        sent += 1
        log(f"{step + 1:3d} {actions.NAMES[action]:8s} -> {reply}")
        prev = actions.push(prev, action)
        if reply.lower() == "ok":
          name = actions.NAMES[action]
          n_commands = 1 if name == "takeoff" else n_commands + 1
          if name == "takeoff":
            flying, xy, heading = True, np.zeros(2), 0.0
          elif name == "land":
            flying = False
            reason = "the policy landed"
            break
          elif name == "forward":
            xy += actions.FORWARD_M * np.array([math.cos(heading), math.sin(heading)])
          else:
            heading += actions.TURN_RAD * (1 if name == "ccw" else -1)
        if step % 10 == 9 and flying:
          battery = _read_int(drone, "battery?")
          if battery <= config.battery_floor:
            reason = f"the battery floor ({battery}%)"
            break
    except TelloError as e:
      reason = f"an error: {e}"
      log(f"stopping on {reason}")
    finally:
      if flying and kill.presses < 2:
        try:
          log(f"landing ({reason}): land -> {drone.send('land')}")
          sent += 1
          flying = False
        except TelloError as e:
          log(f"land got no reply ({e}); sending emergency")
          kill.emergency()
      try:
        drone.send("streamoff", timeout=2.0)
      except TelloError:
        pass
  return {"commands": sent, "landed": not flying, "reason": reason}
