"""The looks only the appearance study trained in, outside the product: a config names one by its
import path (`appearance="research.looks:darkfloor"`), and tello_mj.sim.appearance.draw calls it in
every worker, as `name(rng, room_size)`.

- `darkfloor`: a `random` look (the same draws), then one number and, in DARK_FLOOR of the rooms,
  its floor's HSV value drawn again from DARK_FLOOR_VALUE (hue and saturation kept): darker than
  either family paints a floor.
- `varied`: a `random` look whose surfaces' textures come from the whole bank of the random
  generators and EXTRA_GENERATORS (bank_ids(..., wide=True)), five times the family's own.
"""

import colorsys
import dataclasses

import numpy as np

from tello_mj.sim import appearance

DARK_FLOOR = 0.5  # the share of rooms whose floor is dark
DARK_FLOOR_VALUE = (0.15, 0.45)  # a dark floor's HSV value (both families paint 0.45-1.0)
DARKFLOOR = "research.looks:darkfloor"  # the modes' names in configs
VARIED = "research.looks:varied"


def darkfloor(rng: np.random.Generator, room_size) -> appearance.Appearance:
  look = appearance.draw("random", rng, room_size)
  return dark_floor(look, float(rng.uniform(*DARK_FLOOR_VALUE))) if rng.random() < DARK_FLOOR else look


def varied(rng: np.random.Generator, room_size) -> appearance.Appearance:
  ids = appearance.bank_ids(appearance.RANDOM_GENERATORS + appearance.EXTRA_GENERATORS, wide=True)
  return appearance.draw("random", rng, room_size, texture_ids=ids)


def dark_floor(look: appearance.Appearance, value: float) -> appearance.Appearance:
  """`look` with its floor's tint of HSV value `value`, its hue and saturation kept."""
  hue, saturation, _ = colorsys.rgb_to_hsv(*look.surface("floor").rgb)
  rgb = tuple(float(c) for c in colorsys.hsv_to_rgb(hue, saturation, value))
  return dataclasses.replace(look, surfaces=tuple((name, dataclasses.replace(s, rgb=rgb) if name == "floor" else s)
                                                  for name, s in look.surfaces))
