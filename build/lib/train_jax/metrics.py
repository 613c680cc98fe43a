"""Classification metrics (numpy): accuracy, per-class precision/recall/F1, macro-F1, confusion."""

import cv2
import numpy as np

from tello_mj.actions import N_ACTIONS, NAMES


def confusion(labels: np.ndarray, predictions: np.ndarray, n: int = N_ACTIONS) -> np.ndarray:
  """(n, n) int64 counts: rows are true labels, columns predictions."""
  return np.bincount(np.asarray(labels) * n + np.asarray(predictions), minlength=n * n).reshape(n, n)


def set_accuracy(optimal: np.ndarray, predictions: np.ndarray) -> float:
  """Share of predictions inside their sample's optimal set (5-bit masks)."""
  optimal, predictions = np.asarray(optimal, np.int64), np.asarray(predictions, np.int64)
  return float(np.mean((optimal >> predictions) & 1)) if len(optimal) else 0.0


def summary(matrix: np.ndarray) -> dict:
  """Accuracy, macro-F1 and per-class precision/recall/F1/support from a confusion matrix.

  A class with no predictions has precision 0; with no support, recall 0 (so F1 0), as sklearn.
  """
  matrix = np.asarray(matrix, float)
  tp = np.diag(matrix)
  predicted, support = matrix.sum(axis=0), matrix.sum(axis=1)
  precision = np.divide(tp, predicted, out=np.zeros_like(tp), where=predicted > 0)
  recall = np.divide(tp, support, out=np.zeros_like(tp), where=support > 0)
  f1 = np.divide(2 * precision * recall, precision + recall, out=np.zeros_like(tp),
                 where=(precision + recall) > 0)
  total = matrix.sum()
  return {
      "accuracy": float(tp.sum() / total) if total else 0.0,
      "macro_f1": float(f1.mean()),
      "per_class": {name: {"precision": float(p), "recall": float(r), "f1": float(f), "support": int(s)}
                    for name, p, r, f, s in zip(NAMES, precision, recall, f1, support)},
      "confusion": matrix.astype(int).tolist(),
  }


def confusion_image(matrix: np.ndarray, title: str = "confusion", cell: int = 90) -> np.ndarray:
  """(H, W, 3) uint8 BGR heat map of a confusion matrix with counts and row shares."""
  matrix = np.asarray(matrix)
  n = len(matrix)
  left, top = 110, 70
  image = np.full((top + n * cell + 60, left + n * cell + 20, 3), 255, np.uint8)
  font = cv2.FONT_HERSHEY_SIMPLEX
  cv2.putText(image, title, (10, 28), font, 0.7, (40, 40, 40), 2, cv2.LINE_AA)
  rows = matrix.sum(axis=1, keepdims=True).clip(min=1)
  share = matrix / rows
  for i in range(n):
    cv2.putText(image, NAMES[i], (10, top + i * cell + cell // 2 + 5), font, 0.5, (40, 40, 40), 1, cv2.LINE_AA)
    cv2.putText(image, NAMES[i], (left + i * cell + 10, top - 10), font, 0.5, (40, 40, 40), 1, cv2.LINE_AA)
    for j in range(n):
      shade = int(255 - 200 * share[i, j])
      x0, y0 = left + j * cell, top + i * cell
      cv2.rectangle(image, (x0, y0), (x0 + cell - 2, y0 + cell - 2), (255, shade, shade), thickness=-1)
      ink = (255, 255, 255) if share[i, j] > 0.6 else (40, 40, 40)
      cv2.putText(image, f"{matrix[i, j]:,}", (x0 + 8, y0 + cell // 2 - 4), font, 0.45, ink, 1, cv2.LINE_AA)
      cv2.putText(image, f"{100 * share[i, j]:.0f}%", (x0 + 8, y0 + cell // 2 + 16), font, 0.45, ink, 1, cv2.LINE_AA)
  cv2.putText(image, "rows: true label, columns: predicted", (10, top + n * cell + 35), font, 0.5,
              (40, 40, 40), 1, cv2.LINE_AA)
  return image
