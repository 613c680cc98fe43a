"""Camera effects after rendering, as a real Tello's video has them: exposure and gamma, lens blur,
sensor noise and the blocks of lossy compression. Pure functions of an image, the effects and a
random generator; every effect at zero strength is the identity, so `CameraEffects()` leaves an
image exactly as rendered.

Order, as in a camera: exposure and gamma (the sensor's response), blur (the optics), Gaussian noise
(the sensor), then JPEG compression at `jpeg_quality` (8x8 blocks and ringing, like the Tello's
H.264 stream at low bit rates).
"""

import dataclasses
import functools

import cv2
import numpy as np


@dataclasses.dataclass(frozen=True)
class CameraEffects:
  exposure: float = 1.0  # gain on linear intensity (1: none)
  gamma: float = 1.0  # output = input ** (1 / gamma) on [0, 1] (1: none)
  blur: float = 0.0  # Gaussian blur sigma (px; 0: none)
  noise: float = 0.0  # Gaussian noise sd (grey levels of 255; 0: none)
  jpeg_quality: int = 0  # JPEG quality 1..100 (0: no compression)

  def __post_init__(self):
    if self.exposure <= 0 or self.gamma <= 0:
      raise ValueError(f"exposure and gamma must be positive, got {self.exposure}, {self.gamma}")
    if self.blur < 0 or self.noise < 0:
      raise ValueError(f"blur and noise must be non-negative, got {self.blur}, {self.noise}")
    if not 0 <= self.jpeg_quality <= 100:
      raise ValueError(f"jpeg_quality must be in 0..100, got {self.jpeg_quality}")

  @property
  def identity(self) -> bool:
    return self == CameraEffects()


def noise_field(shape: tuple, rng: np.random.Generator, sd: float) -> np.ndarray:
  """Gaussian noise of standard deviation `sd` grey levels, rounded, of `shape` (a grey image's
  size and a margin for the frames' windows: the camera makes 1.25x at each room load, 0.6 ms) for
  `apply`, as (2, *shape) uint8: the positive part, then the negative part. A frame adds one window
  and subtracts the other, both saturating: the rounded noise added and clipped to 0..255 (each
  pixel has one part zero) at ~1/10 of the cost of drawing, scaling, rounding and clipping floats."""
  levels = np.rint(np.float32(sd) * rng.standard_normal(shape, dtype=np.float32)).astype(np.int16)
  out = np.empty((2, *shape), np.uint8)
  np.clip(levels, 0, 255, out=out[0], casting="unsafe")
  np.clip(-levels, 0, 255, out=out[1], casting="unsafe")
  return out


@functools.lru_cache(maxsize=64)
def _tone_table(exposure: float, gamma: float) -> np.ndarray:
  """The 256-entry lookup table of exposure and gamma (made once per look, not per frame)."""
  levels = np.arange(256) / 255.0
  table = np.clip(np.clip(levels * exposure, 0.0, 1.0) ** (1.0 / gamma) * 255.0 + 0.5, 0, 255).astype(np.uint8)
  table.flags.writeable = False
  return table


def _tone(image: np.ndarray, exposure: float, gamma: float) -> np.ndarray:
  """Exposure and gamma through a lookup table (uint8 in, uint8 out)."""
  return cv2.LUT(image, _tone_table(exposure, gamma))


def apply(image: np.ndarray, effects: CameraEffects, rng: np.random.Generator,
          field: np.ndarray | None = None) -> np.ndarray:
  """`image` (H, W) or (H, W, 3) uint8 with `effects`; same shape and dtype. `rng` draws the noise
  (nothing is drawn when there is none). `field`: the noise of `noise_field(shape, rng,
  effects.noise)`, at least the image's size and of its rank, of which `rng` picks a window for the
  frame (~20x cheaper than drawing every pixel's noise; the same pixels as rounding the noise first)."""
  if image.dtype != np.uint8:
    raise ValueError(f"images must be uint8, got {image.dtype}")
  if effects.identity:
    return image
  out = image
  if effects.exposure != 1.0 or effects.gamma != 1.0:
    out = _tone(out, effects.exposure, effects.gamma)
  if effects.blur > 0:
    out = cv2.GaussianBlur(out, (0, 0), effects.blur)
  if effects.noise > 0:
    if field is None:
      noisy = out + np.float32(effects.noise) * rng.standard_normal(out.shape, dtype=np.float32)
      out = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
    else:
      if field.dtype != np.uint8 or field.ndim != out.ndim + 1 or len(field) != 2:
        raise ValueError(f"a noise field is noise_field's (2, ...) uint8, got {field.dtype} {field.shape}")
      y, x = (int(rng.integers(0, n - m + 1)) for n, m in zip(field.shape[1:3], out.shape[:2]))
      window = field[:, y:y + out.shape[0], x:x + out.shape[1]]
      out = cv2.subtract(cv2.add(out, window[0]), window[1])  # uint8 arithmetic saturates
  if effects.jpeg_quality:
    ok, data = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, effects.jpeg_quality])
    if not ok:
      raise RuntimeError("JPEG encoding failed")
    out = cv2.imdecode(data, cv2.IMREAD_GRAYSCALE if out.ndim == 2 else cv2.IMREAD_UNCHANGED).reshape(image.shape)
  return out
