"""Frozen configuration dataclasses of the room, the drone and its camera (the action set is in
tello_mj.actions; the planner's poses and goal in tello_mj.oracle.planner).

Units: metres, radians and seconds inside; the Tello SDK speaks centimetres and degrees.
"""

import dataclasses


@dataclasses.dataclass(frozen=True)
class RoomConfig:
  """The room, the landing platform and the random obstacles."""

  size: tuple[float, float, float] = (3.3, 3.3, 2.5)  # x, y, z extent (m)
  max_obstacles: int = 10  # obstacle count ~ U{0..max_obstacles}
  max_edge: float = 2.0  # each obstacle edge ~ U(min_edge, max_edge) (m)
  min_edge: float = 0.01  # MuJoCo boxes need a positive size (m)
  platform_size: float = 0.6  # edge of the square landing platform (m)
  platform_thickness: float = 0.01  # (m)
  start_margin: float = 0.10  # free ring around the drone start footprint (m)
  wall_margin: float = 0.10  # drone start keeps this far from the walls (m)
  max_tries: int = 10_000  # rejection-sampling budget per object


@dataclasses.dataclass(frozen=True)
class DroneConfig:
  """How the simulated Tello moves."""

  takeoff_height: float = 1.0  # takeoff rises this far above the surface (m)
  mode: str = "simple"  # "simple" (teleport) or "velocity" (speed profile)
  max_speed: float = 1.0  # linear speed limit in velocity mode (m/s); SDK max 100 cm/s
  max_accel: float = 2.0  # linear acceleration in velocity mode (m/s^2)
  max_yaw_rate: float = 1.5708  # rotation speed limit in velocity mode (rad/s)
  max_yaw_accel: float = 6.2832  # rotation acceleration in velocity mode (rad/s^2)
  ray_grid: int = 3  # rays per side of the collision box face that leads a move

  def __post_init__(self):
    if self.mode not in ("simple", "velocity"):
      raise ValueError(f"mode must be 'simple' or 'velocity', got {self.mode!r}")
    if self.ray_grid < 2:
      raise ValueError("ray_grid must be at least 2 (the face corners)")


@dataclasses.dataclass(frozen=True)
class CameraConfig:
  """The drone camera: a preset of camera.PRESETS and the output size."""

  preset: str = "fisheye"
  width: int = 160  # (px)
  height: int = 120  # (px)
  near: float = 0.05  # (m)
  far: float = 5.0  # (m)
