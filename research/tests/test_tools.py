"""The research tools that draw the docs' pictures and write the model cards."""

import cv2
import numpy as np

from research import looks, ship_model, texture_bank
from tello_mj.sim import appearance


def test_every_look_is_named_on_a_model_card():
  assert set(ship_model.LOOKS) == set(appearance.MODES) | {looks.DARKFLOOR, looks.VARIED}
  assert appearance.MODES[:3] == appearance.FAMILIES


def test_the_texture_bank_picture_shows_every_texture_once_under_the_looks_that_draw_it():
  table = texture_bank.rows()
  assert sorted(i for _, ids in table for i in ids) == list(range(len(appearance.BANK)))
  labels = dict((label.split(" ")[0], label) for label, _ in table)
  assert labels["tiles"] == "tiles (heldout, 6)" and labels["dots"] == "dots (varied only, 16)"
  assert labels["noise"] == "noise (random 6, varied 16)"
  canvas, step = texture_bank.picture(), texture_bank.TILE + texture_bank.GAP
  row, (_, ids) = 5, table[5]
  y, x = texture_bank.GAP + row * step, texture_bank.LABEL + 2 * step
  np.testing.assert_array_equal(canvas[y:y + texture_bank.TILE, x:x + texture_bank.TILE],
                                cv2.resize(appearance.texture(ids[2]), (texture_bank.TILE,) * 2,
                                           interpolation=cv2.INTER_AREA))
