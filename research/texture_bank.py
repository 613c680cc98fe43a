"""The picture of the looks' texture bank in the docs: every bank texture, one row per generator,
named with the looks that draw it (`random`, `heldout`, or `varied` alone).

    python -m research.texture_bank            # writes docs/img/texture_bank.png
"""

import pathlib

import cv2
import numpy as np

from tello_mj.pipeline import files
from tello_mj.sim import appearance

OUT = pathlib.Path(__file__).resolve().parent.parent / "docs" / "img" / "texture_bank.png"
TILE = 48  # px a texture is drawn at (its 64 px resized)
GAP = 4
LABEL = 190  # px of the label column


def drawn_by(generator: str) -> str:
  """Which looks draw `generator`'s patterns."""
  if generator in appearance.HELDOUT_GENERATORS:
    return f"heldout, {appearance.PER_GENERATOR}"
  if generator in appearance.RANDOM_GENERATORS:
    return f"random {appearance.PER_GENERATOR}, varied {appearance.WIDE_PER_GENERATOR}"
  return f"varied only, {appearance.WIDE_PER_GENERATOR}"


def rows() -> list[tuple[str, list[int]]]:
  """(label, texture ids) per generator, in bank order."""
  return [(f"{g} ({drawn_by(g)})", [i for i, made_by in enumerate(appearance.BANK) if made_by == g])
          for g in dict.fromkeys(appearance.BANK)]


def picture() -> np.ndarray:
  """(H, W) uint8: one row of tiles per generator, its label on the left, white between."""
  table = rows()
  width = LABEL + max(len(ids) for _, ids in table) * (TILE + GAP)
  canvas = np.full((len(table) * (TILE + GAP) + GAP, width), 255, np.uint8)
  for r, (label, ids) in enumerate(table):
    y = GAP + r * (TILE + GAP)
    cv2.putText(canvas, label, (4, y + TILE // 2 + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.4, 0, 1, cv2.LINE_AA)
    for c, i in enumerate(ids):
      x = LABEL + c * (TILE + GAP)
      canvas[y:y + TILE, x:x + TILE] = cv2.resize(appearance.texture(i), (TILE, TILE), interpolation=cv2.INTER_AREA)
  return canvas


def main() -> None:
  files.write_png(OUT, picture())
  print(f"wrote {OUT}")


if __name__ == "__main__":
  main()
