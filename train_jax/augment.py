"""Photometric augmentation of training images, drawn per sample: the same grey room seen through
another exposure, gamma, black and white level, and sensor noise (and, where asked, lens blur). It
costs no rendering (the images are already collected) and changes no geometry, so labels stay right.

A sample's tone curve maps grey level v in [0, 1] to black + (white - black) * min(1, gain v) ** (1 /
gamma); its frames (the history network's stacked images) share it, and so do a flight's steps for
the recurrent pilot (`groups`: one camera through a flight). A Gaussian blur of a per-sample (per
flight) sigma in [0, blur] pixels follows where blur > 0 (the default draws none: runs made before
the option see the same images), then Gaussian noise of a per-sample (per flight) sd in [0, noise]
grey levels, drawn afresh for every image: the order of a camera (tello_mj.sim.effects). Samples
marked `sharp` skip the blur alone (their draws unchanged): the recurrent pilot's grey twins
(dagger --twins), where only the drawn looks are to blur. `Photometric.none()` is the identity.
"""

import dataclasses

import cv2
import numpy as np

STREAM = 0xA06  # keeps the augmentation's draws apart from the batches' shuffling
GREY_TWIN = "grey_twin"  # a packed column of flight batches: the step belongs to a grey twin (`flight_batches`)


@dataclasses.dataclass(frozen=True)
class Photometric:
  gain: tuple = (0.6, 1.5)  # range of the gain on linear intensity
  gamma: tuple = (0.7, 1.4)  # range, drawn log-uniform
  black: tuple = (0.0, 0.25)  # range of the level black maps to
  white: tuple = (0.75, 1.0)  # range of the level white maps to
  noise: float = 6.0  # largest noise sd (grey levels of 255)
  blur: float = 0.0  # largest Gaussian blur sigma (pixels; 0: none)

  def __post_init__(self):
    for name in ("gain", "gamma", "black", "white"):
      lo, hi = getattr(self, name)
      if not 0 <= lo <= hi or (name in ("gain", "gamma") and lo <= 0):
        raise ValueError(f"{name} must be a range lo <= hi, positive for gain and gamma, got {(lo, hi)}")
    if self.black[1] >= self.white[0] or self.white[1] > 1 or self.noise < 0 or self.blur < 0:
      raise ValueError("black levels must stay below white ones, white at most 1, noise and blur non-negative")

  @classmethod
  def none(cls) -> "Photometric":
    return cls(gain=(1.0, 1.0), gamma=(1.0, 1.0), black=(0.0, 0.0), white=(1.0, 1.0), noise=0.0)


def tone_tables(n: int, rng: np.random.Generator, p: Photometric = Photometric()) -> np.ndarray:
  """(n, 256) uint8: a tone curve per sample."""
  gain = rng.uniform(*p.gain, (n, 1))
  gamma = np.exp(rng.uniform(np.log(p.gamma[0]), np.log(p.gamma[1]), (n, 1)))
  black, white = rng.uniform(*p.black, (n, 1)), rng.uniform(*p.white, (n, 1))
  levels = np.arange(256) / 255.0
  curve = black + (white - black) * np.minimum(levels[None] * gain, 1.0) ** (1.0 / gamma)
  return np.clip(np.floor(255.0 * curve + 0.5), 0, 255).astype(np.uint8)


def apply(images: np.ndarray, rng: np.random.Generator, p: Photometric = Photometric(),
          groups: np.ndarray | None = None, sharp: np.ndarray | None = None) -> np.ndarray:
  """(B, ...) uint8 images, each sample through its own tone curve and noise; same shape and dtype.
  groups: (B,) non-negative ints; samples of one group share the tone curve and noise sd (default:
  each sample its own group). sharp: (B,) bools, samples left unblurred (default: none). OpenCV
  does the per-pixel work (a lookup table and saturating addition of rounded noise: ~5x faster than
  numpy at 32 x 120 x 160); its noise generator, thread-local, is seeded from `rng`."""
  if images.dtype != np.uint8:
    raise ValueError(f"images must be uint8, got {images.dtype}")
  n = len(images)
  groups = np.arange(n) if groups is None else np.asarray(groups)
  if groups.shape != (n,) or (n and groups.min() < 0):
    raise ValueError(f"groups must be {n} non-negative ints, one a sample")
  k = int(groups.max()) + 1 if n else 0
  tables = tone_tables(k, rng, p)[groups]
  sd = (rng.uniform(0.0, p.noise, k) if p.noise > 0 else np.zeros(k))[groups]
  sigma = (rng.uniform(0.0, p.blur, k) if p.blur > 0 else np.zeros(k))[groups]
  if sharp is not None:
    if np.shape(sharp) != (n,):
      raise ValueError(f"sharp must be {n} bools, one a sample")
    sigma = np.where(sharp, 0.0, sigma)
  cv2.setRNGSeed(int(rng.integers(0, 2**31)))
  out = np.empty_like(images)
  planes = images.reshape(n, -1, images.shape[-1])  # a sample's frames as one 2D image
  noise = np.empty(planes.shape[1:], np.int16)
  for i in range(n):
    toned = cv2.LUT(planes[i], tables[i])
    if sigma[i] > 0:  # frame by frame: a sample's frames are (H, W) images one above the other
      frames = toned.reshape(-1, images.shape[-2], images.shape[-1])
      toned = np.concatenate([cv2.GaussianBlur(f, (0, 0), float(sigma[i])) for f in frames])
    if sd[i] > 0:
      cv2.randn(noise, 0.0, float(sd[i]))  # rounded to whole grey levels
      toned = cv2.add(toned, noise, dtype=cv2.CV_8U)
    out[i] = toned.reshape(images.shape[1:])
  return out


def batches(rows_iter, seed: int, epoch: int, p: Photometric = Photometric(), groups=None, sharp=None):
  """The training batches `rows_iter` with their images augmented; batch k of epoch e draws from
  default_rng([seed, e, k, STREAM]), so a resumed run sees the same images. groups, sharp: None, or
  functions of a batch giving its samples' groups and those left unblurred (`apply`)."""
  for step, rows in enumerate(rows_iter):
    rng = np.random.default_rng([seed, epoch, step, STREAM])
    yield {**rows, "images": apply(rows["images"], rng, p, None if groups is None else groups(rows),
                                   None if sharp is None else sharp(rows))}


def flight_batches(batches_iter, seed: int, epoch: int, p: Photometric = Photometric()):
  """The recurrent pilot's padded flight batches (train_jax.sequences.pad) through `batches`, one
  tone curve a flight (its packed steps' `where` // steps). A batch's GREY_TWIN column, where it has
  one (train_jax.sequences.FlightBatches.read with `mark_twins`), marks the packed steps of grey
  twins: they stay sharp, and the column leaves the batch."""
  for batch in batches(batches_iter, seed, epoch, p, groups=lambda batch: batch["where"] // batch["mask"].shape[1],
                       sharp=lambda batch: batch.get(GREY_TWIN)):
    batch.pop(GREY_TWIN, None)
    yield batch
