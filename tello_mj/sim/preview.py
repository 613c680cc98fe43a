"""A generated scene on disk: scene.xml, scene.json, top.png (map) and view.png (drone camera)."""

import pathlib

import cv2
import numpy as np

from tello_mj.sim import scene, topdown
from tello_mj.sim.config import CameraConfig, DroneConfig, RoomConfig
from tello_mj.sim.rig import Rig


def takeoff_view(params: scene.SceneParams, preset: str) -> np.ndarray:
  """(120, 160) grey image the drone camera sees at the start pose after takeoff, in the room's look."""
  with Rig(params.room, DroneConfig(), CameraConfig(preset=preset)) as rig:
    rig.load(params)
    rig.drone.takeoff()
    return rig.camera.render(rig.stage.data)


def write_scene(seed: int, n_obstacles: int | None, preset: str, out: pathlib.Path,
                room: RoomConfig = RoomConfig(), appearance: str = "default") -> list[str]:
  """Samples scene `seed` (looks of the `appearance` family) and writes its four files (plus the
  marker texture) into `out`. scene.xml has the room's geometry in the default look."""
  params = scene.sample_scene(room, np.random.default_rng(seed), n_obstacles, appearance=appearance)
  scene.write_mjcf(scene.build_spec(params), out)
  scene.save_scene(params, out / "scene.json")
  cv2.imwrite(str(out / "top.png"), topdown.draw_map(params))
  cv2.imwrite(str(out / "view.png"), takeoff_view(params, preset))
  return ["scene.xml", "scene.json", "top.png", "view.png"]
