"""Pure helpers: overlap tests and speed profiles."""

import numpy as np
import pytest

from tello_mj.sim import geometry
from tello_mj.sim.profile import trapezoid_profile


def test_polygons_overlap_separating_axis():
  a = geometry.footprint((0, 0), (1, 1), 0.0)
  assert geometry.polygons_overlap(a, geometry.footprint((1.9, 0), (1, 1), 0.0))
  assert not geometry.polygons_overlap(a, geometry.footprint((2.1, 0), (1, 1), 0.0))
  # A diamond whose corner nearly touches the square's corner: only a diagonal axis separates them.
  assert not geometry.polygons_overlap(a, geometry.footprint((2.5, 2.5), (1, 1), np.pi / 4))
  assert geometry.polygons_overlap(a, geometry.footprint((1.5, 1.5), (1, 1), np.pi / 4))


def test_many_polygons_against_one_overlap_as_each_alone_touching_ones_included():
  rng = np.random.default_rng(0)
  polys = np.array([geometry.footprint(rng.uniform(0, 2, 2), rng.uniform(0.05, 0.5, 2), rng.uniform(0, 6.3))
                    for _ in range(400)] + [geometry.footprint((1.0 + 2 * 0.25, 1.0), (0.25, 0.25), 0.0)])
  other = geometry.footprint((1.0, 1.0), (0.25, 0.25), 0.0)  # the last one touches it along an edge
  alone = [geometry.polygons_overlap(p, other) for p in polys]
  assert geometry.overlapping(polys, other).tolist() == alone and alone[-1] and 50 < sum(alone) < 350


def test_yaw_quat_round_trip():
  for yaw in (-3.0, -0.5, 0.0, 1.0, 3.1):
    assert geometry.quat_yaw(geometry.yaw_quat(yaw)) == pytest.approx(yaw)


@pytest.mark.parametrize("distance, peak", [(0.2, np.sqrt(0.2 * 2.0)), (1.0, 1.0), (3.0, 1.0)])
def test_trapezoid_profile_ends_exactly_and_respects_limits(distance, peak):
  dt = 0.002
  s = trapezoid_profile(distance, max_speed=1.0, max_accel=2.0, dt=dt)
  assert s[-1] == distance and (np.diff(s) >= 0).all()
  v = np.diff(np.r_[0.0, s]) / dt
  assert v.max() <= 1.0 + 1e-9
  assert v.max() == pytest.approx(peak, rel=0.02)  # triangular below 0.5 m, trapezoidal above
  assert (np.abs(np.diff(np.r_[0.0, v])) / dt).max() <= 2.0 * (1 + 1e-6) + 1.0 / dt * 1e-6


def test_trapezoid_profile_of_nothing_is_empty():
  assert trapezoid_profile(0.0, 1.0, 1.0, 0.01).size == 0
