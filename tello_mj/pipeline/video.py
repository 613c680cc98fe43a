"""One test flight as a video: the drone camera beside a top-down map, in the velocity implementation.

The flight is test flight `index` of `tello-mj eval --seed S` (same scene, same policy calls); in the
velocity implementation each command follows its speed profile and ends at the same pose as the
simple one, so the video shows the evaluator's flight, moving.
"""

import dataclasses
import pathlib

import cv2
import numpy as np

from tello_mj.actions import NAMES
from tello_mj.pipeline.evaluate import EvalConfig, Evaluator
from tello_mj.sim import topdown

HEIGHT = 420  # px of each half of the frame
HOLD_S = 0.25  # still frames at the start, after each command's end, and at the end (s)


def view_and_map(params, grey: np.ndarray, drone, trail, height: int = HEIGHT) -> np.ndarray:
  """(height, W, 3) uint8 BGR: the camera frame `grey` beside a top-down map of the room with the
  drone's pose and its `trail` of (x, y) positions."""
  view = cv2.resize(cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR), (height * grey.shape[1] // grey.shape[0], height),
                    interpolation=cv2.INTER_NEAREST)
  top = topdown.draw_map(params, pose=(*drone.position[:2], drone.yaw), trajectory=np.array(trail),
                         scale=(height - 2 * topdown.BORDER) / params.room.size[1])
  top = cv2.resize(top, (top.shape[1] * height // top.shape[0], height))
  return np.concatenate([view, top], axis=1)


def caption(image: np.ndarray, text: str, origin: tuple[int, int], scale: float = 0.6) -> None:
  """Writes `text` into the BGR `image` in place, white on a black outline, its baseline starting at
  `origin`. The outline is the text's own strokes grown by a pixel, so the two line up on every
  OpenCV (a thicker pass of the same text is wider than the thin one on OpenCV 5)."""
  (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
  x0, y0 = max(origin[0] - 2, 0), max(origin[1] - h - 2, 0)
  region = image[y0:origin[1] + base + 2, x0:origin[0] + w + 2]
  mask = np.zeros(region.shape[:2], np.uint8)
  cv2.putText(mask, text, (origin[0] - x0, origin[1] - y0), cv2.FONT_HERSHEY_SIMPLEX, scale, 255, 1, cv2.LINE_AA)
  for alpha, level in ((cv2.dilate(mask, np.ones((3, 3), np.uint8)), 0.0), (mask, 255.0)):
    a = alpha[..., None].astype(np.float32) / 255.0
    region[:] = np.rint(region * (1.0 - a) + level * a).astype(np.uint8)


class _Recorder:
  """Writes a frame every 1/fps s of simulated time; the evaluator calls it after each step."""

  def __init__(self, path: pathlib.Path, fps: float):
    self.path, self.fps = path, fps
    self.writer = None
    self.evaluator = None
    self.next_t = 0.0
    self.trail = []
    self.caption = "landed"
    self.frames = 0

  def on_step(self, data) -> None:
    if data.time + 1e-9 >= self.next_t:
      self.next_t += 1.0 / self.fps
      self.frame()

  def frame(self, repeat: int = 1) -> None:
    ev = self.evaluator
    drone = ev.drone
    self.trail.append(drone.position[:2].copy())
    image = view_and_map(ev.stage.params, ev.camera.render(drone.data), drone, self.trail)
    height, distance, commands = drone.sensors()
    for i, text in enumerate((self.caption, f"height {100 * height:.0f} cm  from takeoff {100 * distance:.0f} cm  "
                              f"commands {commands:.0f}")):
      caption(image, text, (10, 28 + 24 * i))
    if self.writer is None:
      self.writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"), self.fps,
                                    (image.shape[1], image.shape[0]))
      if not self.writer.isOpened():
        raise OSError(f"OpenCV cannot write an mp4 video to {self.path}")
    for _ in range(repeat):
      self.writer.write(image)
      self.frames += 1

  def close(self) -> None:
    if self.writer is not None:
      self.writer.release()


def fly_video(config: EvalConfig, policy, index: int, out, fps: float = 30.0) -> dict:
  """Flies test flight `index` of `config` with the velocity implementation, writing `out` (mp4).

  Returns the flight's record (evaluate.Evaluator.flight) plus "log" (one line per command) and
  "frames" (video frames written).
  """
  config = dataclasses.replace(config, drone=dataclasses.replace(config.drone, mode="velocity"))
  recorder = _Recorder(pathlib.Path(out), fps)
  log = []
  hold = max(1, round(HOLD_S * fps))

  def on_command(step, action, accepted, drone):
    status = "ok" if accepted else "refused"
    if drone.crashed:
      status = "crashed"
    log.append(f"{step + 1:3d} {NAMES[action]:8s} {status:8s} x {drone.position[0]:.2f} "
               f"y {drone.position[1]:.2f} z {drone.position[2]:.2f} m, yaw {np.degrees(drone.yaw):.0f} deg")
    recorder.caption = f"{step + 1}: {NAMES[action]} {status}"
    recorder.frame(hold)

  try:
    with Evaluator(config, policy, on_step=recorder.on_step) as evaluator:
      recorder.evaluator = evaluator
      record = evaluator.flight(index, on_start=lambda drone, params: recorder.frame(hold),
                                on_command=on_command)
      recorder.caption = f"{record['outcome'].replace('_', ' ')} after {record['flight_length']} commands"
      recorder.frame(2 * hold)
  finally:
    recorder.close()
  return {**record, "log": log, "frames": recorder.frames}
