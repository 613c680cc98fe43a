"""The simulated Tello: the SDK's flight commands, crash checks by ray casts, and sensors.

The drone is a mocap body: a command sets its pose, there is no thrust model. In the *simple*
implementation a move teleports to its target; in the *velocity* implementation it follows a
trapezoidal speed profile, one MuJoCo step at a time, and ends at the same pose.
"""

import math
from collections.abc import Callable

import mujoco
import numpy as np

from tello_mj import actions
from tello_mj.sim import geometry
from tello_mj.sim.config import DroneConfig
from tello_mj.sim.profile import trapezoid_profile
from tello_mj.sim.scene import CLEARANCE_GROUP, landing_drop

MOVES = {  # SDK move name -> unit vector in the drone frame (x forward, y left, z up)
    "forward": (1, 0, 0), "back": (-1, 0, 0), "left": (0, 1, 0),
    "right": (0, -1, 0), "up": (0, 0, 1), "down": (0, 0, -1),
}
MOVE_RANGE_CM = (20, 500)
TURN_RANGE_DEG = (1, 360)
GO_RANGE_CM = (-500, 500)
SPEED_RANGE_CM_S = (10, 100)
WORLD_GROUPS = np.array([1, 1, 0, 0, 0, 0], np.uint8)  # the visible room; the drone is in 2 and 3
CLEARANCE_GROUPS = np.eye(6, dtype=np.uint8)[CLEARANCE_GROUP]  # the grown room (scene.py)


class CommandError(ValueError):
  """The Tello SDK refuses this command in the drone's current state (it is not executed)."""


class Drone:
  """A Tello flying in a scene built by `tello_mj.scene`.

  Args:
    model, data: the scene; `data` is advanced by this object.
    config: takeoff height, implementation and velocity limits.
    on_step: called with `data` after every simulation step of the velocity implementation.
  """

  def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, config: DroneConfig = DroneConfig(),
               on_step: Callable[[mujoco.MjData], None] | None = None):
    self.model, self.data, self.config = model, data, config
    self.on_step = on_step
    self._body = model.body("tello").id
    self._mocap = model.body_mocapid[self._body]
    self.half = model.geom("tello_box").size.copy()
    self._geomid = np.zeros(1, np.int32)
    self._direction = np.zeros(3)
    mujoco.mj_kinematics(model, data)
    self.reset(data.mocap_pos[self._mocap].copy(), geometry.quat_yaw(data.mocap_quat[self._mocap]))

  # ---------------------------------------------------------------------------------------------
  # State.

  def reset(self, position: np.ndarray, yaw: float) -> None:
    """Places the drone landed at `position` (m, collision-box centre) with heading `yaw` (rad)."""
    self._set_pose(np.asarray(position, float), yaw)
    self.flying = False
    self.crashed = False
    self.n_commands = 0
    self.takeoff_position = self.position.copy()
    self.speed = self.config.max_speed  # m/s of moves in velocity mode (the SDK's `speed x`)

  def hover_at(self, position, yaw: float) -> None:
    """Places the drone flying at `position` as if it had just taken off from the surface below."""
    self._set_pose(np.asarray(position, float), yaw)
    drop = self.free_distance(np.array([0.0, 0.0, -1.0]))
    self.takeoff_position = self.position - [0.0, 0.0, landing_drop(drop)]
    self.flying, self.crashed, self.n_commands = True, False, 1

  def teleport(self, position, yaw: float) -> None:
    """Moves the drone to a pose without a command (planners probe poses); flags stay as they are."""
    self._set_pose(np.asarray(position, float), yaw)

  @property
  def position(self) -> np.ndarray:
    """(3,) collision-box centre in the world (m)."""
    return self.data.mocap_pos[self._mocap]

  @property
  def yaw(self) -> float:
    """Heading (rad), counter-clockwise from +x seen from above."""
    return geometry.quat_yaw(self.data.mocap_quat[self._mocap])

  def _set_pose(self, position: np.ndarray, yaw: float) -> None:
    self.data.mocap_pos[self._mocap] = position
    self.data.mocap_quat[self._mocap] = geometry.yaw_quat(geometry.wrap_angle(yaw))
    mujoco.mj_kinematics(self.model, self.data)

  # ---------------------------------------------------------------------------------------------
  # Sensors.

  def get_height(self) -> int:
    """Height above the takeoff position (cm), as the SDK's `height?`."""
    return round(100 * (self.position[2] - self.takeoff_position[2]))

  def get_tof(self) -> int:
    """Euclidean distance from the takeoff position (cm)."""
    return round(100 * float(np.linalg.norm(self.position - self.takeoff_position)))

  def sensors(self) -> np.ndarray:
    """(3,) float32 model input: height (m), distance from takeoff (m), commands since takeoff."""
    offset = self.position - self.takeoff_position
    return np.array([offset[2], np.linalg.norm(offset), self.n_commands], np.float32)

  # ---------------------------------------------------------------------------------------------
  # Ray casts.

  def free_distance(self, local_move: np.ndarray, position=None, yaw=None) -> float:
    """How far (m) the drone can travel along a drone-frame move before it touches the room.

    One ray from the centre of the collision box against the room grown by the cylinder that
    holds the box at any yaw (scene.CLEARANCE_GROUP): exact for that cylinder, with no gaps
    between rays. The pose defaults to the drone's own, so a planner can probe other poses.
    Returns inf when nothing is hit.
    """
    if position is None:
      position = self.data.mocap_pos[self._mocap]
    if yaw is None:
      yaw = self.yaw
    # Scalar maths: this is the planner's inner loop and numpy's per-call cost dominates here.
    lx, ly, lz = local_move
    c, s = math.cos(yaw), math.sin(yaw)
    wx, wy = c * lx - s * ly, s * lx + c * ly
    norm = math.sqrt(wx * wx + wy * wy + lz * lz)
    return self.ray(position, (wx / norm, wy / norm, lz / norm))

  def ray(self, position, direction) -> float:
    """Distance (m) from `position` along the unit world `direction` to the grown room; inf if none."""
    d = self._direction
    d[0], d[1], d[2] = direction
    dist = mujoco.mj_ray(self.model, self.data, position, d, CLEARANCE_GROUPS, 1, -1, self._geomid)
    return math.inf if dist < 0 else dist

  def path_clear(self, local_move: np.ndarray, position=None, yaw=None) -> bool:
    """True when the drone can make the drone-frame move (m) without touching the room."""
    lx, ly, lz = local_move
    return self.free_distance(local_move, position, yaw) > math.sqrt(lx * lx + ly * ly + lz * lz)

  def box_path_clear(self, local_move: np.ndarray) -> bool:
    """Reference check: rays from a grid on the collision-box faces that lead the move, against
    the visible room, excluding the drone. Slower, and blind between its rays; tests hold
    `path_clear` to be at least as strict."""
    local_move = np.asarray(local_move, float)
    faces = [geometry.face_grid(self.half, k, math.copysign(1.0, local_move[k]), self.config.ray_grid)
             for k in range(3) if local_move[k]]
    rot = geometry.yaw_matrix(self.yaw)
    world = rot @ local_move
    length = float(np.linalg.norm(world))
    for origin in np.concatenate(faces) @ rot.T + self.position:
      dist = mujoco.mj_ray(self.model, self.data, origin, world / length, WORLD_GROUPS, 1,
                           self._body, self._geomid)
      if 0 <= dist <= length:
        return False
    return True

  # ---------------------------------------------------------------------------------------------
  # Commands. Each returns True when done, False when the drone crashed; refusals raise.

  def _require(self, name: str, flying: bool) -> None:
    if self.crashed:
      raise CommandError(f"{name}: the drone has crashed; reset it first")
    if flying and not self.flying:
      raise CommandError(f"{name}: the drone is landed; take off first")
    if not flying and self.flying:
      raise CommandError(f"{name}: the drone is already flying")

  @staticmethod
  def _check_int(name: str, value, bounds: tuple[int, int], unit: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
      raise CommandError(f"{name}: the argument must be an integer number of {unit}, got {value!r}")
    if not bounds[0] <= value <= bounds[1]:
      raise CommandError(f"{name}: {value} {unit} is outside {bounds[0]}..{bounds[1]}")
    return int(value)

  def _translate(self, local_move: np.ndarray) -> bool:
    """Flies a drone-frame move (m); stops at the first obstacle and marks the drone crashed."""
    length = float(np.linalg.norm(local_move))
    free = self.free_distance(local_move)
    self._glide(local_move / length, min(length, free))
    if free <= length:
      self.crashed = True
      self.flying = False
      return False
    return True

  def _glide(self, local_direction: np.ndarray, distance: float) -> None:
    """Moves `distance` (m) along a drone-frame unit vector, with the profile in velocity mode."""
    start, yaw = self.position.copy(), self.yaw
    direction = geometry.yaw_matrix(yaw) @ local_direction
    if self.config.mode == "velocity":
      for s in trapezoid_profile(distance, min(self.speed, self.config.max_speed), self.config.max_accel,
                                 self.model.opt.timestep):
        self._step_pose(start + s * direction, yaw)
    self._set_pose(start + distance * direction, yaw)

  def _rotate(self, angle: float) -> None:
    start, sign = self.yaw, math.copysign(1.0, angle)
    if self.config.mode == "velocity":
      for s in trapezoid_profile(abs(angle), self.config.max_yaw_rate, self.config.max_yaw_accel,
                                 self.model.opt.timestep):
        self._step_pose(self.position, start + sign * s)
    self._set_pose(self.position.copy(), start + angle)

  def _step_pose(self, position: np.ndarray, yaw: float) -> None:
    self.data.mocap_pos[self._mocap] = position
    self.data.mocap_quat[self._mocap] = geometry.yaw_quat(yaw)
    mujoco.mj_step(self.model, self.data)
    if self.on_step is not None:
      self.on_step(self.data)

  def takeoff(self) -> bool:
    """Rises `config.takeoff_height` above the surface it rests on."""
    self._require("takeoff", flying=False)
    self.takeoff_position = self.position.copy()
    self.n_commands = 1
    self.flying = True
    return self._translate(np.array([0.0, 0.0, self.config.takeoff_height]))

  def land(self) -> bool:
    """Descends vertically onto the first surface below any part of the collision box."""
    self._require("land", flying=True)
    self.n_commands += 1
    drop = self.free_distance(np.array([0.0, 0.0, -1.0]))
    if not math.isfinite(drop):
      raise RuntimeError("no surface below the drone: the scene has no floor")
    self._glide(np.array([0.0, 0.0, -1.0]), float(landing_drop(drop)))
    self.flying = False
    return True

  def move(self, name: str, cm: int) -> bool:
    """up/down/left/right/forward/back by `cm` (20..500) in the drone frame."""
    if name not in MOVES:
      raise CommandError(f"unknown move {name!r}; choose one of {', '.join(MOVES)}")
    cm = self._check_int(name, cm, MOVE_RANGE_CM, "cm")
    self._require(name, flying=True)
    self.n_commands += 1
    return self._translate(np.array(MOVES[name], float) * cm / 100)

  def up(self, cm: int) -> bool:
    return self.move("up", cm)

  def down(self, cm: int) -> bool:
    return self.move("down", cm)

  def left(self, cm: int) -> bool:
    return self.move("left", cm)

  def right(self, cm: int) -> bool:
    return self.move("right", cm)

  def forward(self, cm: int) -> bool:
    return self.move("forward", cm)

  def back(self, cm: int) -> bool:
    return self.move("back", cm)

  def cw(self, deg: int) -> bool:
    """Turns clockwise seen from above (yaw decreases) by `deg` (1..360)."""
    deg = self._check_int("cw", deg, TURN_RANGE_DEG, "deg")
    self._require("cw", flying=True)
    self.n_commands += 1
    self._rotate(-math.radians(deg))
    return True

  def ccw(self, deg: int) -> bool:
    """Turns counter-clockwise seen from above (yaw increases) by `deg` (1..360)."""
    deg = self._check_int("ccw", deg, TURN_RANGE_DEG, "deg")
    self._require("ccw", flying=True)
    self.n_commands += 1
    self._rotate(math.radians(deg))
    return True

  def go(self, x: int, y: int, z: int, speed: int) -> bool:
    """Flies to (x, y, z) cm in the drone frame (x forward, y left, z up) at `speed` cm/s (SDK `go`)."""
    x, y, z = (self._check_int("go", v, GO_RANGE_CM, "cm") for v in (x, y, z))
    speed = self._check_int("go", speed, SPEED_RANGE_CM_S, "cm/s")
    if max(abs(x), abs(y), abs(z)) < MOVE_RANGE_CM[0]:
      raise CommandError(f"go: at least one of x, y, z must be {MOVE_RANGE_CM[0]} cm or more in size")
    self._require("go", flying=True)
    self.n_commands += 1
    kept, self.speed = self.speed, speed / 100
    try:
      return self._translate(np.array([x, y, z], float) / 100)
    finally:
      self.speed = kept

  def set_speed(self, cm_s: int) -> None:
    """The SDK's `speed x`: speed of later moves in velocity mode (10..100 cm/s)."""
    self.speed = self._check_int("speed", cm_s, SPEED_RANGE_CM_S, "cm/s") / 100

  def fall(self) -> None:
    """Motors off: the drone drops onto the surface below it (after a crash, or an `emergency`)."""
    drop = self.free_distance(np.array([0.0, 0.0, -1.0]))
    if math.isfinite(drop):
      self._set_pose(self.position - [0.0, 0.0, float(landing_drop(drop))], self.yaw)
    self.flying = False

  def rc_step(self, velocity, yaw_rate: float, dt: float) -> bool:
    """`dt` seconds of stick control: drone-frame `velocity` (m/s, x forward, y left, z up) and
    `yaw_rate` (rad/s, counter-clockwise). Not a counted command. False when it crashed."""
    if not self.flying:
      return not self.crashed
    if yaw_rate:
      self._set_pose(self.position.copy(), self.yaw + yaw_rate * dt)
    move = np.asarray(velocity, float) * dt
    if not move.any():
      return True
    length = float(np.linalg.norm(move))
    free = self.free_distance(move)
    start, direction = self.position.copy(), geometry.yaw_matrix(self.yaw) @ (move / length)
    self._set_pose(start + min(length, free) * direction, self.yaw)
    if free <= length:
      self.crashed, self.flying = True, False
      return False
    return True

  def execute(self, action: int) -> bool:
    """Runs one command of the learning action set (tello_mj.actions) with its fixed argument."""
    name = actions.NAMES[action]
    if name in actions.ARGS:
      return getattr(self, name)(actions.ARGS[name])
    return getattr(self, name)()
