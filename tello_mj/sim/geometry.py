"""Pure 2-D and 3-D geometry helpers: yaw rotations, footprints, overlap tests.

Angles in radians, lengths in metres. No MuJoCo here. Trigonometry of one angle goes through `math`
(the C library), not numpy, whose AVX-512 loops round some angles to another last bit: the same
seed flies the same poses with and without AVX-512 (docs/decisions.md, "Poses bit for bit across CPUs").
"""

import math

import numpy as np


def wrap_angle(angle: float) -> float:
  """Wraps an angle (rad) into [-pi, pi)."""
  return (angle + np.pi) % (2 * np.pi) - np.pi


def yaw_matrix(yaw: float) -> np.ndarray:
  """(3, 3) rotation about +z by yaw (rad)."""
  c, s = math.cos(yaw), math.sin(yaw)
  return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def yaw_quat(yaw: float) -> np.ndarray:
  """(4,) MuJoCo quaternion (w, x, y, z) of a rotation about +z by yaw (rad)."""
  return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def quat_yaw(quat: np.ndarray) -> float:
  """Yaw (rad) of a MuJoCo quaternion (w, x, y, z) that rotates about +z only."""
  w, _, _, z = quat
  return 2 * math.atan2(z, w)


def footprint(center: tuple[float, float], half: tuple[float, float], yaw: float) -> np.ndarray:
  """(4, 2) corners of a rectangle with half-extents `half`, rotated by yaw, at `center`."""
  hx, hy = half
  local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
  c, s = math.cos(yaw), math.sin(yaw)
  return local @ np.array([[c, s], [-s, c]]) + np.asarray(center)


def polygons_overlap(a: np.ndarray, b: np.ndarray) -> bool:
  """Separating-axis test for two convex polygons given as (n, 2) corner arrays."""
  for poly in (a, b):
    edges = np.roll(poly, -1, axis=0) - poly
    for nx, ny in np.stack([-edges[:, 1], edges[:, 0]], axis=1):
      pa, pb = a @ (nx, ny), b @ (nx, ny)
      if pa.max() < pb.min() or pb.max() < pa.min():
        return False
  return True


def overlapping(polys: np.ndarray, b: np.ndarray) -> np.ndarray:
  """(n,) whether each of the convex polygons `polys` (n, k, 2) overlaps the convex polygon `b`
  (m, 2): polygons_overlap of each, by the same separating axes (each polygon's own edges), all n
  at once (tested to agree, touching polygons included). A single pair stays polygons_overlap's:
  drawing rooms through this one took 2.6x as long."""
  overlap = np.ones(len(polys), bool)
  for own, poly in ((True, polys), (False, b)):
    edges = np.roll(poly, -1, axis=-2) - poly
    normals = np.stack([-edges[..., 1], edges[..., 0]], axis=-1)  # (n, k, 2) or (m, 2)
    for j in range(normals.shape[-2]):
      axis = normals[:, j] if own else normals[j]
      pa = polys[..., 0] * axis[..., None, 0] + polys[..., 1] * axis[..., None, 1]  # (n, k)
      pb = b[:, 0] * axis[..., None, 0] + b[:, 1] * axis[..., None, 1]  # (n, m) or (m,)
      overlap &= ~((pa.max(-1) < pb.min(-1)) | (pb.max(-1) < pa.min(-1)))
  return overlap


def half_extent_xy(half: tuple[float, float], yaw: float) -> tuple[float, float]:
  """Half-extents (m) of the axis-aligned bounding box of a rotated rectangle."""
  c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
  hx, hy = half
  return hx * c + hy * s, hx * s + hy * c


def face_grid(half: np.ndarray, axis: int, sign: float, n: int) -> np.ndarray:
  """(n*n, 3) points spread over one face of a box with half-extents `half` (local frame).

  The face is the one whose outward normal is `sign` times the unit vector of `axis`.
  """
  others = [k for k in range(3) if k != axis]
  u = np.linspace(-half[others[0]], half[others[0]], n)
  v = np.linspace(-half[others[1]], half[others[1]], n)
  uu, vv = np.meshgrid(u, v, indexing="ij")
  points = np.zeros((n * n, 3))
  points[:, axis] = sign * half[axis]
  points[:, others[0]] = uu.ravel()
  points[:, others[1]] = vv.ravel()
  return points


def point_rect_distance(point: tuple[float, float], center: tuple[float, float],
                        half: tuple[float, float], yaw: float) -> float:
  """Distance (m) from a 2-D point to a rotated rectangle (0 inside)."""
  dx, dy = point[0] - center[0], point[1] - center[1]
  c, s = math.cos(yaw), math.sin(yaw)
  lx, ly = abs(c * dx + s * dy) - half[0], abs(-s * dx + c * dy) - half[1]
  return math.hypot(max(lx, 0.0), max(ly, 0.0))
