"""The Tello SDK 2.0 text protocol on the simulated drone, without sockets (server.py adds those).

`Session.handle(text)` takes one command datagram and returns the reply (`ok`, `error ...`, a value)
or None for commands the real drone does not answer (`rc`). `Session.state()` is the state packet
the real drone sends ten times a second. Everything a datagram can hold, bytes included, is
answered or ignored: nothing raises.
"""

import math
import re
import time

import numpy as np

from tello_mj.sim import geometry
from tello_mj.sim.drone import MOVES, CommandError, Drone
from tello_mj.sim.scene import landing_drop

SDK_VERSION = "20"
SERIAL = "0TQZSIMULATED01"
MAX_DATAGRAM = 1024  # longer datagrams are refused
RC_RANGE = 100
RC_SPEED = 1.0  # m/s (and 100 deg/s) at full stick
BATTERY_S_PER_PERCENT = 9.0  # ~15 minutes of flight from 100% (a real Tello flies ~13)
TEMPERATURE = (60, 63)  # templ, temph (deg C)
_INTEGER = re.compile(r"-?[0-9]{1,6}")


def _integers(args) -> list[int] | None:
  """Plain decimal integers (no '+', '_', spaces or fractions, as the SDK reads them), else None."""
  if not all(_INTEGER.fullmatch(a) for a in args):
    return None
  return [int(a) for a in args]


class Session:
  """One simulated Tello behind the SDK.

  Args:
    drone: the simulated drone (landed at its start).
    clock: seconds, monotonic; injected so tests control time.
  """

  def __init__(self, drone: Drone, clock=time.monotonic):
    self.drone = drone
    self.clock = clock
    self.sdk_mode = False
    self.streaming = False
    self.rc = np.zeros(4)  # a b c d: left/right, back/forward, down/up, yaw, -100..100
    self._t0 = clock()
    self._motor_s = 0.0  # seconds with the motors on (the SDK's `time`)
    self._last_tick = self._t0
    self._start_yaw = drone.yaw
    self._last_pose = (drone.position.copy(), self._t0)
    self._velocity = np.zeros(3)
    self.log = []  # notes for the server's reply log

  # ---------------------------------------------------------------------------------------------
  # Time: battery and flight time advance, and rc sticks fly, between datagrams.

  def tick(self) -> None:
    now = self.clock()
    dt = max(0.0, now - self._last_tick)
    self._last_tick = now
    if self.drone.flying:
      self._motor_s += dt
      if self.rc.any() and dt > 0:
        a, b, c, d = self.rc / RC_RANGE
        ok = self.drone.rc_step(np.array([b, -a, c]) * RC_SPEED, -math.radians(100) * d, min(dt, 0.1))
        if not ok:
          self._crashed("rc")
    position = self.drone.position.copy()
    last, t = self._last_pose
    if now > t:
      self._velocity = (position - last) / (now - t)
      self._last_pose = (position, now)

  @property
  def battery(self) -> int:
    return max(0, 100 - int(self._motor_s / BATTERY_S_PER_PERCENT))

  # ---------------------------------------------------------------------------------------------
  # Commands.

  def handle(self, data) -> str | None:
    """The reply to one datagram (bytes or str), or None when the drone stays silent."""
    try:
      return self._handle(data)
    except Exception as e:  # nothing a client sends may stop the server
      self.log.append(f"internal error on {data!r}: {type(e).__name__}: {e}")
      return "error"

  def _handle(self, data) -> str | None:
    if isinstance(data, (bytes, bytearray)):
      if len(data) > MAX_DATAGRAM:
        return "error command too long"
      try:
        data = bytes(data).decode("ascii")
      except UnicodeDecodeError:
        return "error not an ASCII command"
    words = data.strip().split()
    if not words:
      return "error empty command"
    name, args = words[0].lower(), words[1:]
    self.tick()
    if name == "command":
      self.sdk_mode = True
      return "ok"
    if not self.sdk_mode:
      return "error send 'command' first to enter SDK mode"
    if name.endswith("?"):
      return self._read(name, args)
    if name in MOVES:
      return self._run(lambda cm: self.drone.move(name, cm), args, 1, name)
    if name in ("cw", "ccw"):
      return self._run(getattr(self.drone, name), args, 1, name)
    if name == "go":
      return self._run(self.drone.go, args, 4, name)
    if name == "takeoff":
      return self._run(self.drone.takeoff, args, 0, name)
    if name == "land":
      self.rc[:] = 0
      return self._run(self.drone.land, args, 0, name)
    if name == "speed":
      return self._run(self.drone.set_speed, args, 1, name, flight=False)
    if name == "rc":
      return self._rc(args)
    if name == "emergency":
      self.rc[:] = 0
      if self.drone.flying:
        self.drone.fall()
      return "ok"
    if name == "stop":
      self.rc[:] = 0
      return "ok" if self.drone.flying else "error not flying"
    if name in ("streamon", "streamoff"):
      if args:
        return f"error {name} takes no arguments"
      self.streaming = name == "streamon"
      return "ok"
    if name in ("keepalive", "motoron", "motoroff"):
      return "ok"
    if name in ("flip", "curve", "jump", "mon", "moff", "mdirection", "wifi", "ap", "port",
                "setfps", "setbitrate", "setresolution", "downvision", "throwfly"):
      return f"error {name} is not simulated"
    return f"error unknown command {name[:32]!r}"

  def _run(self, command, args, n_args: int, name: str, flight: bool = True) -> str:
    if len(args) != n_args:
      return f"error {name} takes {n_args} argument{'s' if n_args != 1 else ''}"
    values = _integers(args)
    if values is None:
      return f"error {name}: arguments must be integers"
    if flight and self.drone.crashed:
      return "error the drone crashed (motor stop); restart the server"
    try:
      done = command(*values)
    except CommandError as e:
      return f"error {e}"
    if flight and done is False:
      self._crashed(name)
      return "error the drone crashed"
    self.tick()
    return "ok"

  def _crashed(self, name: str) -> None:
    self.drone.fall()
    self.rc[:] = 0
    pos = self.drone.position
    self.log.append(f"crash during {name} at x {pos[0]:.2f} y {pos[1]:.2f} m; the drone fell and "
                    "stays down")

  def _rc(self, args) -> str | None:
    if len(args) != 4:
      return "error rc takes 4 arguments"
    values = _integers(args)
    if values is None:
      return "error rc: arguments must be integers"
    values = np.array(values, float)
    if np.any(np.abs(values) > RC_RANGE):
      return f"error rc: values must be in -{RC_RANGE}..{RC_RANGE}"
    self.rc = values
    return None  # the real drone does not answer rc

  # ---------------------------------------------------------------------------------------------
  # Reads and state.

  def _read(self, name: str, args) -> str:
    if args:
      return f"error {name} takes no arguments"
    d = self.drone
    values = {
        "speed?": lambda: str(round(100 * d.speed)),
        "battery?": lambda: str(self.battery),
        "time?": lambda: str(int(self._motor_s)),
        "height?": lambda: str(self.height_cm()),
        "tof?": lambda: f"{10 * self.tof_cm()}mm",
        "temp?": lambda: str(sum(TEMPERATURE) // 2),
        "attitude?": lambda: f"pitch:0;roll:0;yaw:{self.yaw_deg()};",
        "baro?": lambda: str(round(float(d.position[2]))),  # m
        "acceleration?": lambda: "agx:0.00;agy:0.00;agz:-1000.00;",
        "wifi?": lambda: "90",
        "sdk?": lambda: SDK_VERSION,
        "sn?": lambda: SERIAL,
        "active?": lambda: "ok",
    }
    if name not in values:
      return f"error unknown read command {name[:32]!r}"
    return values[name]()

  def height_cm(self) -> int:
    """`h`: height above the takeoff point (cm), 0 when landed."""
    return self.drone.get_height() if self.drone.flying else 0

  def tof_cm(self) -> int:
    """`tof`: the downward range finder (cm) from the drone's underside to the surface below its
    centre; like the real sensor it reads 10 cm when closer (or landed). The ray already ends
    where the underside would touch (the grown room), so it is the landing drop itself."""
    below = float(landing_drop(self.drone.ray(self.drone.position, (0.0, 0.0, -1.0))))
    return max(10, round(100 * below)) if math.isfinite(below) else 10

  def yaw_deg(self) -> int:
    """Heading relative to the power-on heading, clockwise positive (deg), as the Tello reports."""
    return round(-math.degrees(geometry.wrap_angle(self.drone.yaw - self._start_yaw)))

  def state(self) -> str:
    """The state packet, fields in the SDK's order and units."""
    self.tick()
    vx, vy, vz = self._velocity
    c, s = math.cos(self.drone.yaw), math.sin(self.drone.yaw)
    forward, left = c * vx + s * vy, -s * vx + c * vy  # drone frame
    return (f"pitch:0;roll:0;yaw:{self.yaw_deg()};vgx:{round(10 * forward)};vgy:{round(-10 * left)};"
            f"vgz:{round(-10 * vz)};templ:{TEMPERATURE[0]};temph:{TEMPERATURE[1]};tof:{self.tof_cm()};"
            f"h:{self.height_cm()};bat:{self.battery};baro:{float(self.drone.position[2]) * 100:.2f};"
            f"time:{int(self._motor_s)};agx:0.00;agy:0.00;agz:-1000.00;\r\n")
