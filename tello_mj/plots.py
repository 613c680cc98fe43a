"""Small charts drawn with OpenCV (no plotting library): bar charts for label and outcome shares."""

import cv2
import numpy as np

INK = (40, 40, 40)
BAR = (180, 120, 40)  # BGR


def bar_chart(values, names, title: str, width: int = 640, height: int = 400) -> np.ndarray:
  """(height, width, 3) uint8 BGR bar chart of non-negative `values`, labelled with counts and %."""
  values = np.asarray(values, float)
  image = np.full((height, width, 3), 255, np.uint8)
  font = cv2.FONT_HERSHEY_SIMPLEX
  cv2.putText(image, title, (20, 32), font, 0.7, INK, 2, cv2.LINE_AA)
  left, right, top, bottom = 50, width - 20, 60, height - 50
  cv2.line(image, (left, bottom), (right, bottom), INK, 1)
  n = max(len(values), 1)
  slot = (right - left) / n
  peak = values.max() if values.size and values.max() > 0 else 1.0
  total = values.sum() if values.sum() > 0 else 1.0
  for i, (v, name) in enumerate(zip(values, names)):
    x0, x1 = int(left + i * slot + 0.15 * slot), int(left + (i + 1) * slot - 0.15 * slot)
    y = int(bottom - (bottom - top - 20) * v / peak)
    cv2.rectangle(image, (x0, y), (x1, bottom), BAR, thickness=-1)
    cv2.putText(image, f"{v:,.0f} ({100 * v / total:.1f}%)", (x0 - 6, y - 8), font, 0.42, INK, 1,
                cv2.LINE_AA)
    cv2.putText(image, str(name), (x0, bottom + 22), font, 0.5, INK, 1, cv2.LINE_AA)
  return image
