"""What every flight loop flies with: one Stage (a model for all scenes), the drone in it and its
camera, released together. Collection, evaluation and DAgger build on it."""

import math

import numpy as np

from tello_mj.sim import scene
from tello_mj.sim.camera import Camera
from tello_mj.sim.config import CameraConfig, DroneConfig, RoomConfig
from tello_mj.sim.drone import Drone
from tello_mj.sim.stage import Stage


class Rig:
  """A stage for `room`, a drone (`on_step`: its per-physics-step hook) and its camera.

  A context manager: leaving it frees the camera's GL context. `share`: a rig of the same room
  and camera whose GL context this one renders with (Camera's `share`; close this one first).
  """

  def __init__(self, room: RoomConfig, drone: DroneConfig, camera: CameraConfig, on_step=None,
               share: "Rig | None" = None):
    self._configs = (room, drone, camera)
    self._sharers = []  # rigs made by `sharing`, closed with this one
    self.stage = Stage(room)
    self.drone = Drone(self.stage.model, self.stage.data, drone, on_step=on_step)
    self.camera = Camera(self.stage.model, camera, share=None if share is None else share.camera)

  def load(self, params, landed: bool = True) -> None:
    """Makes the stage the room `params`; `landed`: the drone landed at the room's start."""
    self.stage.load(params)
    self.camera.set_look(params.appearance)
    if landed:
      self.drone.reset(scene.start_position(params), params.start.yaw)

  def scene_columns(self, params, path: list) -> dict:
    """A flight table's columns for the room loaded now, the drone at its start."""
    p, d = params.platform, self.drone.position
    return {"n_obstacles": len(params.obstacles), "obstacle_volume": params.total_obstacle_volume,
            "start_distance": math.hypot(d[0] - p.x, d[1] - p.y), "bfs_length": len(path)}

  def render_grey(self) -> np.ndarray:
    """The camera's frame of the drone's current state as the grey room would show it (the default
    look: no textures, colours, lights, effects or mount jitter of the room's own): the room's grey
    twin. The room's look is back afterwards, its camera noise undrawn."""
    with self.stage.grey_look(), self.camera.plain():
      return self.camera.render(self.stage.data)

  def platform_pixels(self) -> int:
    """Pixels of the drone camera's image that show the platform, at the drone's current pose:
    those that change when the platform is moved out of the room (two renders)."""
    data, platform = self.stage.data, self.stage.model.geom("platform").id
    seen = self.camera.render(data, effects=False)
    kept = data.geom_xpos[platform].copy()
    data.geom_xpos[platform] = kept + (0.0, 0.0, -100.0)
    try:
      hidden = self.camera.render(data, effects=False)
    finally:
      data.geom_xpos[platform] = kept
    return int(np.count_nonzero(seen != hidden))

  def sharing(self, n: int) -> list:
    """This rig and n - 1 more of its room, drone and camera (without its `on_step`) that render
    with its GL context, for flights flown side by side; made once, kept, and closed with it."""
    while len(self._sharers) < n - 1:
      self._sharers.append(Rig(*self._configs, share=self))
    return [self, *self._sharers[:n - 1]]

  def close(self) -> None:
    for rig in self._sharers:  # (before the context they render with)
      rig.close()
    self._sharers = []
    self.camera.close()

  def __enter__(self):
    return self

  def __exit__(self, *exc) -> None:
    self.close()
