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


def rate_chart(rates, labels, names, title: str, width: int = 640, height: int = 400) -> np.ndarray:
  """Bars of shares in [0, 1] (None: no data, no bar) on a fixed 0..100% scale, each bar captioned
  with its own label (e.g. "93% of 97")."""
  image = np.full((height, width, 3), 255, np.uint8)
  font = cv2.FONT_HERSHEY_SIMPLEX
  cv2.putText(image, title, (20, 32), font, 0.7, INK, 2, cv2.LINE_AA)
  left, right, top, bottom = 50, width - 20, 70, height - 50
  for share in (0.0, 0.5, 1.0):
    y = int(bottom - (bottom - top) * share)
    cv2.line(image, (left, y), (right, y), (215, 215, 215) if share else INK, 1)
    cv2.putText(image, f"{100 * share:.0f}%", (6, y + 4), font, 0.4, INK, 1, cv2.LINE_AA)
  slot = (right - left) / max(len(names), 1)
  for i, (rate, label, name) in enumerate(zip(rates, labels, names)):
    x0, x1 = int(left + i * slot + 0.15 * slot), int(left + (i + 1) * slot - 0.15 * slot)
    if rate is not None:
      y = int(bottom - (bottom - top) * rate)
      cv2.rectangle(image, (x0, y), (x1, bottom), BAR, thickness=-1)
      cv2.putText(image, label, (x0 - 4, y - 8), font, 0.36, INK, 1, cv2.LINE_AA)
    cv2.putText(image, str(name), (x0, bottom + 22), font, 0.5, INK, 1, cv2.LINE_AA)
  return image


def _ticks(lo: float, hi: float) -> np.ndarray:
  """About five round tick values covering lo..hi."""
  span = max(hi - lo, 1e-9)
  step = 10 ** np.floor(np.log10(span / 5))
  for m in (1, 2, 5, 10):
    if span / (m * step) <= 6:
      step *= m
      break
  top = np.ceil(hi / step - 1e-9) * step  # the last tick is at or above hi
  return np.arange(np.floor(lo / step) * step, top + step / 2, step)


def scatter(series, title: str, xlabel: str, ylabel: str, lines=(), width: int = 640,
            height: int = 480, connect: bool = False, y_max: float | None = None,
            y_min: float = 0.0) -> np.ndarray:
  """(height, width, 3) BGR scatter plot; the x axis starts at 0, the y axis at `y_min`.

  Args:
    series: (name, (n, 2) points, BGR colour) per group; the legend shows names with counts.
    lines: (slope, label) lines y = slope * x through the origin, drawn dashed.
    connect: join each group's points in order (a line chart).
    y_max: a fixed top of the y axis (e.g. 100 for percentages).
    y_min: the bottom of the y axis (a band such as 70-100% shows differences a 0-100% axis
      flattens); points below it are drawn on it.
  """
  image = np.full((height, width, 3), 255, np.uint8)
  font = cv2.FONT_HERSHEY_SIMPLEX
  cv2.putText(image, title, (20, 30), font, 0.65, INK, 2, cv2.LINE_AA)
  left, right, top, bottom = 60, width - 20, 70, height - 55
  points = [np.asarray(p, float).reshape(-1, 2) for _, p, _ in series]
  every = np.concatenate(points) if points else np.zeros((0, 2))
  x_hi = float(every[:, 0].max()) if len(every) else 1.0
  y_hi = float(every[:, 1].max()) if len(every) else 1.0
  y_hi = y_max if y_max is not None else y_hi
  xt, yt = _ticks(0.0, max(x_hi, 1e-6)), _ticks(y_min, max(y_hi, y_min + 1e-6))
  x_hi, y_lo, y_hi = float(xt[-1]), float(yt[0]), float(yt[-1])

  def px(x, y):
    y = max(y, y_lo)
    return (int(round(left + (right - left) * x / x_hi)),
            int(round(bottom - (bottom - top) * (y - y_lo) / (y_hi - y_lo))))

  for v in xt:
    x, _ = px(v, 0)
    cv2.line(image, (x, top), (x, bottom), (230, 230, 230), 1)
    cv2.putText(image, f"{v:g}", (x - 8, bottom + 18), font, 0.4, INK, 1, cv2.LINE_AA)
  for v in yt:
    _, y = px(0, v)
    cv2.line(image, (left, y), (right, y), (230, 230, 230), 1)
    cv2.putText(image, f"{v:g}", (8, y + 4), font, 0.4, INK, 1, cv2.LINE_AA)
  cv2.rectangle(image, (left, top), (right, bottom), INK, 1)
  cv2.putText(image, xlabel, ((left + right) // 2 - 60, height - 12), font, 0.5, INK, 1, cv2.LINE_AA)
  cv2.putText(image, ylabel, (left + 6, top + 16), font, 0.5, INK, 1, cv2.LINE_AA)
  for slope, label in lines:
    x_start, x_end = min(x_hi, y_lo / slope), min(x_hi, y_hi / slope)
    a, b = np.array(px(x_start, slope * x_start)), np.array(px(x_end, slope * x_end))
    for s in np.arange(0, 1, 0.04):  # dashes
      cv2.line(image, tuple((a + (b - a) * s).astype(int)), tuple((a + (b - a) * (s + 0.02)).astype(int)),
               (120, 120, 120), 1, cv2.LINE_AA)
    cv2.putText(image, label, (b[0] - 70, b[1] + 16), font, 0.4, (120, 120, 120), 1, cv2.LINE_AA)
  for (name, _, colour), pts in zip(series, points):
    if connect and len(pts) > 1:
      cv2.polylines(image, [np.array([px(x, y) for x, y in pts], np.int32)], False, colour, 2, cv2.LINE_AA)
    for x, y in pts:
      cv2.circle(image, px(x, y), 3, colour, -1, cv2.LINE_AA)
  x = left  # the legend, one row above the plot
  for (name, _, colour), pts in zip(series, points):
    cv2.circle(image, (x + 5, 50), 5, colour, -1, cv2.LINE_AA)
    text = f"{name} ({len(pts)})"
    cv2.putText(image, text, (x + 14, 55), font, 0.42, INK, 1, cv2.LINE_AA)
    x += 24 + cv2.getTextSize(text, font, 0.42, 1)[0][0]
  return image
