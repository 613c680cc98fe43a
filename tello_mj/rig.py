"""What every flight loop flies with: one Stage (a model for all scenes), the drone in it and its
camera, released together. Collection, evaluation and DAgger build on it."""

from tello_mj.camera import Camera
from tello_mj.config import CameraConfig, DroneConfig, RoomConfig
from tello_mj.drone import Drone
from tello_mj.stage import Stage


class Rig:
  """A stage for `room`, a drone (`on_step`: its per-physics-step hook) and its camera.

  A context manager: leaving it frees the camera's GL context.
  """

  def __init__(self, room: RoomConfig, drone: DroneConfig, camera: CameraConfig, on_step=None):
    self.stage = Stage(room)
    self.drone = Drone(self.stage.model, self.stage.data, drone, on_step=on_step)
    self.camera = Camera(self.stage.model, camera)

  def close(self) -> None:
    self.camera.close()

  def __enter__(self):
    return self

  def __exit__(self, *exc) -> None:
    self.close()
