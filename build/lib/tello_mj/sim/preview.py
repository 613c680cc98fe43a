"""A generated scene on disk: scene.xml, scene.json, top.png (map) and view.png (drone camera)."""

import pathlib

import cv2
import mujoco
import numpy as np

from tello_mj.sim import scene, topdown
from tello_mj.sim.camera import Camera
from tello_mj.sim.config import CameraConfig, DroneConfig, RoomConfig
from tello_mj.sim.drone import Drone


def takeoff_view(params: scene.SceneParams, preset: str) -> np.ndarray:
  """(120, 160) grey image the drone camera sees at the start pose after takeoff."""
  model = scene.build_spec(params).compile()
  data = mujoco.MjData(model)
  drone = Drone(model, data, DroneConfig())
  drone.takeoff()
  with Camera(model, CameraConfig(preset=preset)) as camera:
    return camera.render(data)


def write_scene(seed: int, n_obstacles: int | None, preset: str, out: pathlib.Path,
                room: RoomConfig = RoomConfig()) -> list[str]:
  """Samples scene `seed` and writes its four files (plus the marker texture) into `out`."""
  params = scene.sample_scene(room, np.random.default_rng(seed), n_obstacles)
  scene.write_mjcf(scene.build_spec(params), out)
  scene.save_scene(params, out / "scene.json")
  cv2.imwrite(str(out / "top.png"), topdown.draw_map(params))
  cv2.imwrite(str(out / "view.png"), takeoff_view(params, preset))
  return ["scene.xml", "scene.json", "top.png", "view.png"]
