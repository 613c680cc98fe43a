"""research/looks.py: the looks only the appearance study drew, named in configs by import path."""

import dataclasses

import numpy as np
import pytest

from research import looks
from tello_mj.pipeline.collect import CollectConfig
from tello_mj.sim import appearance, scene
from tello_mj.sim.config import RoomConfig

ROOM = (3.3, 3.3, 2.5)


def _draws(family: str, n: int = 400) -> list:
  return [appearance.draw(family, np.random.default_rng(seed), ROOM) for seed in range(n)]


def test_configs_and_rooms_take_the_looks_by_their_import_paths():
  for path in (looks.DARKFLOOR, looks.VARIED):
    assert CollectConfig(samples=10, appearance=path).appearance == path
    room = scene.sample_scene(RoomConfig(), np.random.default_rng(3), appearance=path)
    geometry = scene.sample_scene(RoomConfig(), np.random.default_rng(3))
    assert room.appearance.family == "random" and dataclasses.replace(room, appearance=geometry.appearance) == geometry
  with pytest.raises(ValueError, match="look function"):
    CollectConfig(samples=10, appearance="research.looks:sepia")


def test_varied_rooms_are_random_ones_with_textures_of_the_wide_bank_never_held_out_ones():
  pairs = [(looks.varied(np.random.default_rng(s), ROOM), appearance.draw("random", np.random.default_rng(s), ROOM))
           for s in range(400)]
  wide = set(appearance.bank_ids(appearance.RANDOM_GENERATORS + appearance.EXTRA_GENERATORS, wide=True))
  held_out = set(appearance.bank_ids(appearance.HELDOUT_GENERATORS))
  assert len(wide) == 6 * appearance.WIDE_PER_GENERATOR and not wide & held_out
  assert not set(appearance.EXTRA_GENERATORS) & set(appearance.HELDOUT_GENERATORS)
  textures = [s.texture for v, _ in pairs for name, s in v.surfaces if name != "platform"]
  assert set(textures) <= wide and len(set(textures)) > 90  # most of the 96 drawn in 1,600 surfaces
  assert {appearance.BANK[t] for t in textures} == set(appearance.RANDOM_GENERATORS + appearance.EXTRA_GENERATORS)
  assert sum(t >= appearance.FAMILY_BANK for t in textures) > 0.75 * len(textures)  # 78 of 96 ids are new
  strip = lambda a: dataclasses.replace(a, surfaces=tuple((n, dataclasses.replace(s, texture=0))  # noqa: E731
                                                          for n, s in a.surfaces))
  assert all(v.family == "random" and strip(v) == strip(r) for v, r in pairs)  # every other draw is random's
  assert looks.varied(np.random.default_rng(9), ROOM) == looks.varied(np.random.default_rng(9), ROOM)


def test_darkfloor_rooms_are_random_ones_half_with_a_darker_floor():
  import colorsys
  pairs = [(looks.darkfloor(np.random.default_rng(s), ROOM), appearance.draw("random", np.random.default_rng(s), ROOM))
           for s in range(400)]
  dark = [(d, r) for d, r in pairs if d != r]
  assert 0.4 < len(dark) / len(pairs) < 0.6 and all(d.family == "random" for d, _ in pairs)
  hsv = lambda rgb: colorsys.rgb_to_hsv(*rgb)  # noqa: E731
  values = [hsv(d.surface("floor").rgb)[2] for d, _ in dark]
  assert looks.DARK_FLOOR_VALUE[0] <= min(values) and max(values) <= looks.DARK_FLOOR_VALUE[1]
  assert min(hsv(s.rgb)[2] for f in ("random", "heldout") for a in _draws(f) for _, s in a.surfaces) >= 0.45
  for d, r in dark:  # only the floor's value changes: its hue and saturation, every other draw as `random`'s
    assert np.allclose(hsv(d.surface("floor").rgb)[:2], hsv(r.surface("floor").rgb)[:2])
    assert dataclasses.replace(d, surfaces=r.surfaces) == r
    assert [n for (n, a), (_, b) in zip(d.surfaces, r.surfaces) if a != b] == ["floor"]
