"""Fixed filters in front of the recurrent pilot's encoder (`train --input-norm
local|lowpass|exposure|equalize`).

`local`: local contrast normalisation. Each pixel becomes its difference from a Gaussian-weighted
mean of its neighbourhood, divided by the same neighbourhood's spread:

    d = x - G(x),    y = d / sqrt(G(d * d) + EPS),    G: Gaussian blur of sigma SIGMA px

stored back as grey levels, 128 + SCALE * y (clipped to 0..255), so the network's input stays
uint8 and the encoder reads it as it reads a camera frame. What a room's lights and tints change
slowly across the image (brightness, contrast) falls out; edges and textures stay.

`lowpass`: a Gaussian blur of sigma LOWPASS_SIGMA px. What a camera adds at the finest scales (lens
blur, sensor noise, compression blocks) matters less to a network that never sees those scales: a
blur of sigma b on top of it leaves sqrt(LOWPASS_SIGMA^2 + b^2), little more than LOWPASS_SIGMA.

`exposure`: a fixed auto-exposure. Each frame is scaled by one gain so that its mean is
EXPOSURE_MEAN grey levels (clipped to 0..255), as a camera's automatic exposure would: a room lit
dimly or painted dark reaches the encoder as bright as the grey room; its shapes, edges and the
differences between its surfaces stay.

`equalize`: histogram equalisation (cv2.equalizeHist). Each frame's grey levels are mapped by its
own cumulative histogram, so they spread over 0..255 whatever the room's tints: a dark floor's
levels, which a gain leaves squeezed together under bright walls, are pulled apart. The mapping
only ever raises a level with the levels below it, so what is darker stays darker.

Each is applied after the training augmentation (which plays the camera) and to every frame a
policy flies on, never to what a dataset stores.
"""

import cv2
import numpy as np

from tello_mj.choices import INPUT_NORMS

SIGMA = 4.0  # px at 160x120: the neighbourhood (not tuned: the value of the first measurement, docs/decisions.md)
SCALE = 32.0  # grey levels a unit of normalised contrast (+-4 spreads fit in 0..255)
EPS = 1e-3  # (of [0, 1] grey squared) keeps flat regions from being amplified into noise
LOWPASS_SIGMA = 1.0  # px at 160x120 (CHANGELOG.md, "Low-pass input": 1.0 kept more than 1.5 per step)
EXPOSURE_MEAN = 128.0  # grey levels: mid-grey (the grey room's frames: median mean 130, docs/decisions.md)


def _frame_by_frame(images: np.ndarray, filter_frame) -> np.ndarray:
  """uint8 frames (..., H, W) -> `filter_frame` of each (H, W) one, uint8 of the same shape."""
  flat = np.asarray(images).reshape(-1, *np.shape(images)[-2:])
  out = np.empty(flat.shape, np.uint8)
  for i, frame in enumerate(flat):
    out[i] = filter_frame(frame)
  return out.reshape(np.shape(images))


def _local_frame(frame: np.ndarray) -> np.ndarray:
  x = frame.astype(np.float32) / 255.0
  d = x - cv2.GaussianBlur(x, (0, 0), SIGMA, borderType=cv2.BORDER_REPLICATE)
  spread = np.sqrt(cv2.GaussianBlur(d * d, (0, 0), SIGMA, borderType=cv2.BORDER_REPLICATE) + EPS)
  return np.clip(np.rint(128.0 + SCALE * d / spread), 0, 255)


def local(images: np.ndarray) -> np.ndarray:
  """uint8 frames (..., H, W) -> their local contrast normalisation, uint8 of the same shape."""
  return _frame_by_frame(images, _local_frame)


def lowpass(images: np.ndarray) -> np.ndarray:
  """uint8 frames (..., H, W) -> the same through a Gaussian blur of sigma LOWPASS_SIGMA, uint8."""
  return _frame_by_frame(images, lambda frame: cv2.GaussianBlur(frame, (0, 0), LOWPASS_SIGMA,
                                                                borderType=cv2.BORDER_REPLICATE))


def _exposure_frame(frame: np.ndarray) -> np.ndarray:
  x = frame.astype(np.float32)
  return np.clip(np.rint(x * (EXPOSURE_MEAN / max(float(x.mean()), 1.0))), 0, 255)


def exposure(images: np.ndarray) -> np.ndarray:
  """uint8 frames (..., H, W) -> each scaled to a mean of EXPOSURE_MEAN grey levels, uint8."""
  return _frame_by_frame(images, _exposure_frame)


def equalize(images: np.ndarray) -> np.ndarray:
  """uint8 frames (..., H, W) -> each through its own histogram equalisation, uint8."""
  return _frame_by_frame(images, cv2.equalizeHist)


FILTERS = {"local": local, "lowpass": lowpass, "exposure": exposure, "equalize": equalize}
NORMS = INPUT_NORMS  # "none": the frame as the camera gives it (every model made before the option), then FILTERS'


def check(norm: str) -> None:
  if norm not in NORMS:
    raise ValueError(f"input_norm must be one of {', '.join(NORMS)}, got {norm!r}")


def apply(images: np.ndarray, norm: str) -> np.ndarray:
  """`images` as a network of input normalisation `norm` sees them (NORMS; "none": as they are)."""
  check(norm)
  return images if norm == "none" else FILTERS[norm](images)
