"""Top-down maps of a scene drawn with OpenCV: walls, obstacles, platform, drone and path."""

import cv2
import numpy as np

from tello_mj.sim import geometry
from tello_mj.sim.scene import TELLO_HALF, SceneParams

BORDER = 12  # px around the room
WALL = (60, 60, 60)
FLOOR = (235, 235, 235)
PLATFORM = (60, 160, 60)  # BGR
DRONE = (200, 90, 20)


def _to_px(points: np.ndarray, params: SceneParams, scale: float) -> np.ndarray:
  """World (x, y) in metres -> integer pixel (col, row) with +y up."""
  points = np.atleast_2d(points)
  col = BORDER + points[:, 0] * scale
  row = BORDER + (params.room.size[1] - points[:, 1]) * scale
  return np.round(np.stack([col, row], axis=1)).astype(np.int32)


def draw_map(params: SceneParams, pose: tuple[float, float, float] | None = None,
             trajectory: np.ndarray | None = None, scale: float = 120.0) -> np.ndarray:
  """(H, W, 3) uint8 BGR map.

  Args:
    params: the scene.
    pose: drone (x, y, yaw) in m and rad; defaults to the start pose.
    trajectory: optional (n, 2+) drone positions (m) drawn as a polyline.
    scale: pixels per metre.
  """
  w = int(round(params.room.size[0] * scale)) + 2 * BORDER
  h = int(round(params.room.size[1] * scale)) + 2 * BORDER
  image = np.full((h, w, 3), WALL, np.uint8)
  corners = _to_px(np.array([[0, 0], [params.room.size[0], params.room.size[1]]]), params, scale)
  cv2.rectangle(image, tuple(corners[0]), tuple(corners[1]), FLOOR, thickness=-1)
  half = params.room.platform_size / 2
  p = params.platform
  pad = _to_px(geometry.footprint((p.x, p.y), (half, half), p.yaw), params, scale)
  cv2.fillPoly(image, [pad], PLATFORM, lineType=cv2.LINE_AA)
  inner = _to_px(geometry.footprint((p.x, p.y), (half / 2, half / 2), p.yaw), params, scale)
  cv2.polylines(image, [inner], True, (255, 255, 255), 2, lineType=cv2.LINE_AA)
  # Taller obstacles are drawn later, so they stay visible where footprints overlap.
  for o in sorted(params.obstacles, key=lambda o: o.size[2]):
    grey = int(255 * o.grey)
    poly = _to_px(geometry.footprint((o.x, o.y), (o.size[0] / 2, o.size[1] / 2), o.yaw), params, scale)
    cv2.fillPoly(image, [poly], (grey, grey, grey), lineType=cv2.LINE_AA)
    cv2.polylines(image, [poly], True, (20, 20, 20), 1, lineType=cv2.LINE_AA)
  # The walls go on last: obstacles may reach through them, the map stops at the room.
  cv2.rectangle(image, (0, 0), (w - 1, h - 1), WALL, thickness=2 * BORDER - 1)
  if trajectory is not None and len(trajectory) > 1:
    cv2.polylines(image, [_to_px(np.asarray(trajectory)[:, :2], params, scale)], False, DRONE, 2,
                  lineType=cv2.LINE_AA)
  x, y, yaw = pose if pose is not None else (params.start.x, params.start.y, params.start.yaw)
  body = _to_px(geometry.footprint((x, y), TELLO_HALF[:2], yaw), params, scale)
  cv2.fillPoly(image, [body], DRONE, lineType=cv2.LINE_AA)
  nose = np.array([[x, y], [x + 0.25 * np.cos(yaw), y + 0.25 * np.sin(yaw)]])
  tip = _to_px(nose, params, scale)
  cv2.arrowedLine(image, tuple(tip[0]), tuple(tip[1]), DRONE, 2, line_type=cv2.LINE_AA, tipLength=0.35)
  return image
