"""The picture of room looks in the docs: the drone camera after takeoff (160x120 grey, as the network
sees it) in rooms 0-15 of the scene seeds, under `random` (left) and `heldout` (right) looks.

    python -m research.appearance_grid            # writes docs/img/appearance_grid.png
"""

import os
import pathlib

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from tello_mj import actions  # noqa: E402
from tello_mj.pipeline import files  # noqa: E402
from tello_mj.sim import scene  # noqa: E402
from tello_mj.sim.config import CameraConfig, DroneConfig, RoomConfig  # noqa: E402
from tello_mj.sim.rig import Rig  # noqa: E402

OUT = pathlib.Path(__file__).resolve().parent.parent / "docs" / "img" / "appearance_grid.png"


def views(family: str, rooms: int = 16) -> list[np.ndarray]:
  out = []
  with Rig(RoomConfig(), DroneConfig(), CameraConfig()) as rig:
    for seed in range(rooms):
      rig.load(scene.sample_scene(RoomConfig(), np.random.default_rng(seed), appearance=family))
      rig.drone.execute(actions.TAKEOFF)
      out.append(rig.camera.render(rig.stage.data))
  return out


def grid(images: list[np.ndarray], columns: int = 4, gap: int = 4) -> np.ndarray:
  h, w = images[0].shape
  rows = -(-len(images) // columns)
  canvas = np.full((rows * (h + gap) - gap, columns * (w + gap) - gap), 255, np.uint8)
  for i, image in enumerate(images):
    r, c = divmod(i, columns)
    canvas[r * (h + gap):r * (h + gap) + h, c * (w + gap):c * (w + gap) + w] = image
  return canvas


def main() -> None:
  left, right = grid(views("random")), grid(views("heldout"))
  title = np.full((30, left.shape[1] * 2 + 24), 255, np.uint8)
  for x, text in ((6, "random (training)"), (left.shape[1] + 30, "heldout (never in training)")):
    cv2.putText(title, text, (x, 21), cv2.FONT_HERSHEY_SIMPLEX, 0.6, 0, 1, cv2.LINE_AA)
  body = np.hstack([left, np.full((left.shape[0], 24), 255, np.uint8), right])
  files.write_png(OUT, np.vstack([title, body]))
  print(f"wrote {OUT}")


if __name__ == "__main__":
  main()
