"""The landing-platform marker: concentric black and white squares around an H pad."""

import cv2
import numpy as np

MARKER_SIZE = 256  # texture edge (px)


def draw_marker(size: int = MARKER_SIZE) -> np.ndarray:
  """(size, size) uint8 grey marker: 0 black, 255 white.

  Rings alternate black and white from the border inward (widths 1/16 of the edge), and the centre
  holds a black H on white, so the pad reads at any yaw and from 2-3 m away at 160x120.
  """
  image = np.full((size, size), 255, np.uint8)
  ring = size // 16
  for k in range(4):
    lo, hi = k * ring, size - 1 - k * ring
    cv2.rectangle(image, (lo, lo), (hi, hi), 0 if k % 2 == 0 else 255, thickness=-1)
  # The inner white field then an H made of two posts and a bar.
  lo, hi = 4 * ring, size - 1 - 4 * ring
  cv2.rectangle(image, (lo, lo), (hi, hi), 255, thickness=-1)
  post = size // 10
  top, bottom = size // 2 - size // 5, size // 2 + size // 5
  left, right = size // 2 - size // 6, size // 2 + size // 6
  cv2.rectangle(image, (left - post // 2, top), (left + post // 2, bottom), 0, thickness=-1)
  cv2.rectangle(image, (right - post // 2, top), (right + post // 2, bottom), 0, thickness=-1)
  cv2.rectangle(image, (left, size // 2 - post // 2), (right, size // 2 + post // 2), 0, thickness=-1)
  return image
