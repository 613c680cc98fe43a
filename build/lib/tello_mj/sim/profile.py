"""Speed profiles for the velocity implementation: trapezoidal, or triangular when too short."""

import math

import numpy as np


def trapezoid_profile(distance: float, max_speed: float, max_accel: float, dt: float) -> np.ndarray:
  """Positions along a move from rest to rest, one per simulation step.

  Args:
    distance: length of the move (m or rad), >= 0.
    max_speed: speed limit (m/s or rad/s), > 0.
    max_accel: acceleration limit (m/s^2 or rad/s^2), > 0.
    dt: simulation step (s), > 0.
  Returns:
    (n,) travelled distance after steps 1..n; the last entry is exactly `distance`. The speed rises at
    `max_accel`, holds at `max_speed` if the move is long enough (trapezoid) and falls back to zero.
  """
  if distance <= 0:
    return np.zeros(0)
  ramp = max_speed**2 / max_accel  # distance spent accelerating plus decelerating at full speed
  if distance >= ramp:
    t_acc = max_speed / max_accel
    t_total = 2 * t_acc + (distance - ramp) / max_speed
  else:  # triangular: the peak speed stays below max_speed
    t_acc = math.sqrt(distance / max_accel)
    t_total = 2 * t_acc
  peak = max_accel * t_acc
  n = max(1, math.ceil(t_total / dt - 1e-9))
  t = np.minimum(np.arange(1, n + 1) * dt, t_total)
  rising = 0.5 * max_accel * np.minimum(t, t_acc) ** 2
  cruising = peak * np.clip(t - t_acc, 0, t_total - 2 * t_acc)
  t_dec = np.clip(t - (t_total - t_acc), 0, t_acc)
  falling = peak * t_dec - 0.5 * max_accel * t_dec**2
  s = rising + cruising + falling
  s[-1] = distance
  return s
