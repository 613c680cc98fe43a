"""How a room looks, apart from its geometry: surface textures and colours, lights, camera effects
and a small camera-mount jitter, drawn from the room's own generator.

Three families: `default` (today's grey room: nothing is drawn), `random` (for training) and
`heldout` (for testing what training never saw); the mode `mixed` (for training too) draws each
room's look from `default` or `random`, half each. A mode may also be the import path of a function
`module:name` that draws a look, `name(rng, room_size)`; the looks a study drew (research.looks)
are named so, and every worker imports the function itself. The two drawn families share no texture
generator, no colour and no light layout: textures come from a fixed bank whose ids are split by
generator (`RANDOM_GENERATORS` / `HELDOUT_GENERATORS`), hues from alternating 30 deg bins, lights
from the upper (random) or lower (heldout) part of the room. The bank holds more patterns than the
families draw (`WIDE_PER_GENERATOR` of the random generators and three generators of its own,
`EXTRA_GENERATORS`), for looks that pass `texture_ids` to `draw`. Textures are grey patterns made
with numpy (`texture`); a surface's colour tints its pattern.
"""

import colorsys
import dataclasses
import functools
import importlib
import math

import numpy as np

from tello_mj.choices import APPEARANCES
from tello_mj.sim.effects import CameraEffects

FAMILIES = ("default", "random", "heldout")
MODES = APPEARANCES  # what rooms may ask for by name: FAMILIES and "mixed" (or a look function's import path, above)
MIXED_RANDOM = 0.5  # "mixed": the share of rooms drawn from `random`
SURFACES = ("floor", "ceiling", "walls", "obstacles", "platform")  # the platform: a tint of its marker
RANDOM_GENERATORS = ("noise", "stripes", "checks")
HELDOUT_GENERATORS = ("grain", "tiles")
GENERATORS = RANDOM_GENERATORS + HELDOUT_GENERATORS
PER_GENERATOR = 6  # bank textures per generator (fixed patterns, seed BANK_SEED)
EXTRA_GENERATORS = ("dots", "blotches", "plaid")  # the wide bank's only: the random side's, never held-out
WIDE_PER_GENERATOR = 16  # the wide bank's patterns per generator (the first PER_GENERATOR of random's are random's)
BANK = (tuple(g for g in GENERATORS for _ in range(PER_GENERATOR))  # texture id -> its generator
        + tuple(g for g in RANDOM_GENERATORS for _ in range(WIDE_PER_GENERATOR - PER_GENERATOR))
        + tuple(g for g in EXTRA_GENERATORS for _ in range(WIDE_PER_GENERATOR)))
FAMILY_BANK = len(GENERATORS) * PER_GENERATOR  # ids below it: the families' own (random's and heldout's)
BANK_SEED = 20261214
TEXTURE_SIZE = 64  # (px)
HUE_BIN = 30.0  # deg: random draws hues from even bins, heldout from odd ones
MAX_LIGHTS = 3
MAX_BLUR = {"random": 0.8, "heldout": 1.2}  # px: the largest lens blur sigma each family draws (half its rooms)
EFFECT_PARTS = {"tone": {"exposure": 1.0, "gamma": 1.0}, "blur": {"blur": 0.0}, "noise": {"noise": 0.0},
                "jpeg": {"jpeg_quality": 0}}  # one camera effect each, as the grey room has it
PARTS = ("surfaces", "lights", "effects", "jitter", *EFFECT_PARTS)  # what `without` can take from a look


@dataclasses.dataclass(frozen=True)
class Surface:
  """A surface class's look: bank texture id (-1: the default look) and RGB tint in [0, 1]."""

  texture: int = -1
  rgb: tuple = (1.0, 1.0, 1.0)


@dataclasses.dataclass(frozen=True)
class Light:
  """A directional light: position (m), unit direction, diffuse and ambient intensity (grey)."""

  pos: tuple
  dir: tuple
  diffuse: float
  ambient: float


@dataclasses.dataclass(frozen=True)
class Appearance:
  """A room's look. `Appearance()` is the default one (renders exactly as a room without it)."""

  family: str = "default"
  surfaces: tuple = ()  # (name, Surface) per entry of SURFACES; () for the default look
  lights: tuple = ()  # Light, 1..MAX_LIGHTS; () for the default light
  effects: CameraEffects = CameraEffects()
  tilt_deg: float = 0.0  # camera mount jitter: extra pitch (deg)
  fov_deg: float = 0.0  # camera mount jitter: extra field of view (deg)
  noise_seed: int = 0  # seeds the camera noise of this room's frames

  def __post_init__(self):
    if self.family not in FAMILIES:
      raise ValueError(f"appearance must be one of {', '.join(FAMILIES)}, got {self.family!r}")

  @property
  def is_default(self) -> bool:
    return self == Appearance()

  def surface(self, name: str) -> Surface:
    return dict(self.surfaces).get(name, Surface())


def bank_ids(generators, wide: bool = False) -> list[int]:
  """The bank's texture ids made by `generators`, generator by generator: the families' own
  PER_GENERATOR each, or (`wide`) every one of BANK."""
  return [i for g in generators for i, made_by in enumerate(BANK) if made_by == g and (wide or i < FAMILY_BANK)]


def _value_noise(rng: np.random.Generator, n: int, x: np.ndarray, y: np.ndarray) -> np.ndarray:
  """Smooth noise in [0, 1] at (x, y) in [0, 1): an (n + 1)^2 grid of uniform values, bilinearly
  interpolated."""
  coarse = rng.random((n + 1, n + 1))
  gx, gy = x * n, y * n
  i, j = gx.astype(int), gy.astype(int)
  fx, fy = gx - i, gy - j
  return (coarse[j, i] * (1 - fx) * (1 - fy) + coarse[j, i + 1] * fx * (1 - fy)
          + coarse[j + 1, i] * (1 - fx) * fy + coarse[j + 1, i + 1] * fx * fy)


@functools.cache
def texture(texture_id: int, size: int = TEXTURE_SIZE) -> np.ndarray:
  """(size, size) uint8 grey pattern of bank texture `texture_id`; the same id, the same pixels
  (made once a process, read-only: every stage's bank shares them)."""
  generator = BANK[texture_id]
  rng = np.random.default_rng([BANK_SEED, texture_id])
  y, x = np.mgrid[0:size, 0:size] / size
  if generator == "noise":  # smooth value noise
    v = _value_noise(rng, int(rng.integers(4, 12)), x, y)
  elif generator == "stripes":
    angle, period = rng.uniform(0, math.pi), rng.uniform(0.08, 0.3)
    v = 0.5 + 0.5 * np.sign(np.sin(2 * math.pi * (x * math.cos(angle) + y * math.sin(angle)) / period))
  elif generator == "checks":
    n = int(rng.integers(2, 9))
    v = ((np.floor(x * n) + np.floor(y * n)) % 2).astype(float)
  elif generator == "dots":  # discs on a jittered grid
    n, radius = int(rng.integers(3, 8)), rng.uniform(0.15, 0.4)
    cx, cy = np.floor(x * n), np.floor(y * n)
    centre = rng.uniform(0.3, 0.7, (n, n, 2))
    v = (np.hypot(x * n - cx - centre[cy.astype(int), cx.astype(int), 0],
                  y * n - cy - centre[cy.astype(int), cx.astype(int), 1]) < radius).astype(float)
  elif generator == "blotches":  # two-tone patches: value noise cut at its median
    smooth = _value_noise(rng, int(rng.integers(3, 9)), x, y)
    v = (smooth > np.median(smooth)).astype(float)
  elif generator == "plaid":  # two sets of stripes crossing at random angles, averaged (three levels)
    v = np.zeros_like(x)
    for _ in range(2):
      angle, period = rng.uniform(0, math.pi), rng.uniform(0.1, 0.35)
      v += 0.5 * (np.sin(2 * math.pi * (x * math.cos(angle) + y * math.sin(angle)) / period) > 0)
  elif generator == "grain":  # wood-like: rings of a distorted distance from an off-image centre
    cx, cy, rings = rng.uniform(-1, 2), rng.uniform(-1, 2), rng.uniform(3, 9)
    r = np.hypot(x - cx, (y - cy) * 0.25) + 0.03 * np.sin(2 * math.pi * 3 * y + rng.uniform(0, 6))
    v = 0.5 + 0.5 * np.sin(2 * math.pi * rings * r)
  else:  # tiles: bright tiles separated by dark grout lines
    n, grout = int(rng.integers(2, 6)), rng.uniform(0.04, 0.12)
    fx, fy = (x * n) % 1.0, (y * n) % 1.0
    v = np.where((fx < grout) | (fy < grout), 0.0, 1.0)
  lo, hi = rng.uniform(0.45, 0.7), rng.uniform(0.85, 1.0)  # contrast: a pattern, not black and white
  grey = np.round(255 * (lo + (hi - lo) * v)).astype(np.uint8)
  grey.flags.writeable = False
  return grey


def obstacle_rgb(tint, grey: float) -> np.ndarray:
  """The RGB of an obstacle of shade `grey` (scene.Obstacle.grey) under the obstacles' `tint`: each
  keeps its own shade, so neighbouring obstacles stay apart in the image."""
  return np.clip(np.asarray(tint, float) * (0.55 + grey), 0, 1)


def hue_bin(hue_deg: float) -> int:
  return int(hue_deg % 360 // HUE_BIN)


def _colour(rng: np.random.Generator, family: str) -> tuple:
  bins = [b for b in range(int(360 // HUE_BIN)) if b % 2 == (0 if family == "random" else 1)]
  hue = (rng.choice(bins) + rng.uniform(0.0, 1.0)) * HUE_BIN % 360
  saturation, value = rng.uniform(0.05, 0.6), rng.uniform(0.45, 1.0)
  return tuple(float(c) for c in colorsys.hsv_to_rgb(hue / 360, saturation, value))


def _light(rng: np.random.Generator, family: str, room_size, n_lights: int) -> Light:
  """A light aimed at a point of the floor; the room's ambient (0.3-0.6, as the default headlight's
  0.5) is shared by its lights."""
  sx, sy, sz = room_size
  z = rng.uniform(0.72 * sz, 0.98 * sz) if family == "random" else rng.uniform(0.24 * sz, 0.56 * sz)
  pos = (float(rng.uniform(0.1, 0.9) * sx), float(rng.uniform(0.1, 0.9) * sy), float(z))
  target = np.array([rng.uniform(0.2, 0.8) * sx, rng.uniform(0.2, 0.8) * sy, 0.0])
  d = target - np.array(pos)
  d /= np.linalg.norm(d)
  return Light(pos, tuple(float(v) for v in d), float(rng.uniform(0.3, 0.7)), float(rng.uniform(0.3, 0.6) / n_lights))


def _effects(rng: np.random.Generator, family: str) -> CameraEffects:
  strong = family == "heldout"
  return CameraEffects(exposure=float(rng.uniform(0.7, 1.3)), gamma=float(rng.uniform(0.8, 1.25)),
                       blur=float(rng.uniform(0.0, MAX_BLUR[family])) if rng.random() < 0.5 else 0.0,
                       noise=float(rng.uniform(0.0, 8.0 if strong else 5.0)),
                       jpeg_quality=int(rng.integers(15, 50) if strong else rng.integers(40, 96))
                       if rng.random() < 0.5 else 0)  # half the rooms compressed (its cost: docs/benchmarks.md)


def draw(mode: str, rng: np.random.Generator, room_size=(3.3, 3.3, 2.5), texture_ids=None) -> Appearance:
  """A room's look from its own generator (`mode`: one of MODES, or a look function's import path
  `module:name`, called as `name(rng, room_size)`); `default` draws nothing (the room's other draws
  and its pixels stay as they were), `mixed` one number, then a `random` look or the default one.
  `texture_ids`: the bank ids the surfaces' textures are drawn from (default: the family's own)."""
  if isinstance(mode, str) and ":" in mode:
    return _look_function(mode)(rng, room_size)  # (which checks it)
  check_mode(mode)
  family = ("random" if rng.random() < MIXED_RANDOM else "default") if mode == "mixed" else mode
  if family == "default":
    return Appearance()
  ids = texture_ids or bank_ids(RANDOM_GENERATORS if family == "random" else HELDOUT_GENERATORS)
  surfaces = tuple((name, Surface(-1 if name == "platform" else int(rng.choice(ids)), _colour(rng, family)))
                   for name in SURFACES)
  n_lights = int(rng.integers(1, MAX_LIGHTS + 1))
  lights = tuple(_light(rng, family, room_size, n_lights) for _ in range(n_lights))
  return Appearance(family=family, surfaces=surfaces, lights=lights, effects=_effects(rng, family),
                    tilt_deg=float(rng.uniform(-5.0, 5.0)), fov_deg=float(rng.uniform(-3.0, 3.0)),
                    noise_seed=int(rng.integers(0, 2**31)))


def _look_function(path: str):
  """The function `module:name` names (ValueError when it does not import or is not callable)."""
  module, _, name = path.partition(":")
  try:
    function = getattr(importlib.import_module(module), name)
  except (ImportError, AttributeError, ValueError) as error:
    raise ValueError(f"appearance {path!r} does not name a look function ({error})") from None
  if not callable(function):
    raise ValueError(f"appearance {path!r} is not a look function")
  return function


def without(look: Appearance, parts) -> Appearance:
  """`look` less some of its PARTS, each back to the grey room's: "surfaces" (textures and colours,
  the platform's tint too), "lights", "effects" (every camera effect; one of them: "tone" for
  exposure and gamma, "blur", "noise", "jpeg") or "jitter" (the camera mount's); to measure what each
  costs a pilot. A look without surfaces, lights, effects and jitter renders the grey room's pixels."""
  parts = tuple(parts)
  check_parts(parts)
  if look.is_default or not parts:
    return look
  return dataclasses.replace(
      look, surfaces=() if "surfaces" in parts else look.surfaces, lights=() if "lights" in parts else look.lights,
      effects=CameraEffects() if "effects" in parts else dataclasses.replace(
          look.effects, **{k: v for p in parts for k, v in EFFECT_PARTS.get(p, {}).items()}),
      tilt_deg=0.0 if "jitter" in parts else look.tilt_deg, fov_deg=0.0 if "jitter" in parts else look.fov_deg)


def check_parts(parts) -> None:
  """ValueError unless every one of `parts` is one of PARTS."""
  unknown = [p for p in parts if p not in PARTS]
  if unknown:
    raise ValueError(f"a look's parts are {', '.join(PARTS)}; got {unknown[0]!r}")


def check_mode(mode: str) -> None:
  """ValueError unless `mode` is one of MODES or the import path of a look function."""
  if not isinstance(mode, str) or (mode not in MODES and ":" not in mode):
    raise ValueError(f"appearance must be one of {', '.join(MODES)} or a look function's module:name, got {mode!r}")
  if ":" in mode:
    _look_function(mode)


def to_dict(appearance: Appearance) -> dict:
  return dataclasses.asdict(appearance)


def from_dict(raw: dict) -> Appearance:
  """Inverse of `to_dict` (KeyError / TypeError on a malformed dict)."""
  return Appearance(
      family=raw["family"],
      surfaces=tuple((name, Surface(s["texture"], tuple(s["rgb"]))) for name, s in raw["surfaces"]),
      lights=tuple(Light(tuple(li["pos"]), tuple(li["dir"]), li["diffuse"], li["ambient"]) for li in raw["lights"]),
      effects=CameraEffects(**raw["effects"]), tilt_deg=raw["tilt_deg"], fov_deg=raw["fov_deg"],
      noise_seed=raw["noise_seed"])
