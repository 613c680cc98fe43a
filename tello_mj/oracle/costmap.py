"""Room-wide maps for the optimal-path search: a goal-rooted cost-to-go that guides it, and a flood
fill of the free space that proves a platform unreachable.

Both work on a grid of `MAP_CELL` squares at the flight height, where the drone's centre is free
when its bounding cylinder (scene.DRONE_RADIUS) clears every wall and every obstacle taller than
its underside, as in `scene.is_free`.

The cost-to-go is a breadth-first search backwards from the platform over (cell, heading) with the
five commands' moves from cell centres: a turn changes the heading, a forward moves the centre 20 cm
and lands in the cell holding the new centre (the same cell offset for every cell of one heading),
allowed when the start, middle and end centres are free; `land` ends in a cell whose centre is
within the goal radius. It is an estimate of the commands left, not a bound (a cell's centre stands
for poses up to half a cell away), so the search takes the larger of it and a true lower bound.

The flood fill over-approximates the free space: a cell is open when any point of it could be free
(its centre's clearance exceeds the drone's radius less half the cell's diagonal). A continuous free
path only crosses open cells, each next to the last, so a platform disk in no open component with
the drone is truly unreachable.
"""

import functools
import math

import cv2
import numpy as np

from tello_mj.actions import FORWARD_M as STEP
from tello_mj.actions import TURN_RAD as TURN
from tello_mj.sim.scene import DRONE_HALF_HEIGHT, DRONE_RADIUS, SceneParams

MAP_CELL = 0.05  # grid edge of the cost-to-go (m)
FILL_CELL = 0.01  # grid edge of the flood fill (m)
HEADINGS = 36


def clearance(params: SceneParams, z: float, xy: np.ndarray) -> np.ndarray:
  """(...) distance (m) from the points xy (..., 2) at height z to the nearest wall or obstacle
  that a drone centred there could touch (0 inside one)."""
  sx, sy, _ = params.room.size
  x, y = xy[..., 0], xy[..., 1]
  out = np.minimum(np.minimum(x, sx - x), np.minimum(y, sy - y))
  for o in params.obstacles:
    if z - DRONE_HALF_HEIGHT >= o.size[2]:
      continue  # the drone flies over it
    dx, dy = x - o.x, y - o.y
    c, s = math.cos(o.yaw), math.sin(o.yaw)
    lx = np.maximum(np.abs(c * dx + s * dy) - o.size[0] / 2, 0.0)
    ly = np.maximum(np.abs(-s * dx + c * dy) - o.size[1] / 2, 0.0)
    out = np.minimum(out, np.hypot(lx, ly))
  return out


def _centres(params: SceneParams, cell: float = MAP_CELL) -> np.ndarray:
  """(nx, ny, 2) centres of a grid's cells (m); read-only, shared by every room of one size."""
  return _grid(tuple(params.room.size[:2]), cell)


@functools.lru_cache(maxsize=4)
def _grid(size: tuple[float, float], cell: float) -> np.ndarray:
  nx, ny = (math.ceil(v / cell) for v in size)
  xs, ys = (np.arange(nx) + 0.5) * cell, (np.arange(ny) + 0.5) * cell
  grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1)
  grid.setflags(write=False)
  return grid


def cell_of(x: float, y: float, shape: tuple, cell: float = MAP_CELL) -> tuple[int, int]:
  """Grid cell (i, j) holding the point (x, y), clipped to the grid."""
  return (min(max(int(x // cell), 0), shape[0] - 1), min(max(int(y // cell), 0), shape[1] - 1))


def forward_offsets(yaw0: float, fraction: float = 1.0) -> np.ndarray:
  """(36, 2) offsets of the cell holding a cell centre moved `fraction` of a forward at heading
  yaw0 + a * 10 deg."""
  yaws = yaw0 + TURN * np.arange(HEADINGS)
  return np.floor(0.5 + fraction * STEP * np.stack([np.cos(yaws), np.sin(yaws)], axis=-1) / MAP_CELL).astype(np.int64)


@functools.lru_cache(maxsize=16)
def cost_to_go(params: SceneParams, z: float, yaw0: float, radius: float) -> np.ndarray:
  """(nx, ny, 36) commands from a flying drone in cell (i, j) at heading yaw0 + a * 10 deg to a
  landing on the platform, by the grid's moves (inf where they find none). Cached per room, height,
  heading lattice and radius: a flight's searches share one map. The array is read-only."""
  centres = _centres(params)
  nx, ny = centres.shape[:2]
  free = clearance(params, z, centres) > DRONE_RADIUS
  offsets = forward_offsets(yaw0)
  # allowed[i, j, a]: a forward from cell (i, j) at heading a.
  allowed = np.zeros((nx, ny, HEADINGS), bool)
  for a, (di, dj) in enumerate(offsets):
    lo_i, hi_i, lo_j, hi_j = max(0, -di), min(nx, nx - di), max(0, -dj), min(ny, ny - dj)
    here = free[lo_i:hi_i, lo_j:hi_j]
    there = free[lo_i + di:hi_i + di, lo_j + dj:hi_j + dj]
    allowed[lo_i:hi_i, lo_j:hi_j, a] = here & there
  for a, (di, dj) in enumerate(forward_offsets(yaw0, 0.5)):  # and the cell of the middle is free
    lo_i, hi_i, lo_j, hi_j = max(0, -di), min(nx, nx - di), max(0, -dj), min(ny, ny - dj)
    middle = np.zeros((nx, ny), bool)
    middle[lo_i:hi_i, lo_j:hi_j] = free[lo_i + di:hi_i + di, lo_j + dj:hi_j + dj]
    allowed[:, :, a] &= middle

  cost = np.full(nx * ny * HEADINGS, np.inf)
  gx, gy = params.platform.x, params.platform.y
  goal = free & (np.hypot(centres[..., 0] - gx, centres[..., 1] - gy) < radius)
  frontier = np.flatnonzero(np.repeat(goal.reshape(-1), HEADINGS))
  cost[frontier] = 1  # land
  allowed = allowed.reshape(-1)
  level = 1
  while len(frontier):
    level += 1
    cell, a = frontier // HEADINGS, frontier % HEADINGS
    turned = np.concatenate([cell * HEADINGS + (a + 1) % HEADINGS, cell * HEADINGS + (a - 1) % HEADINGS])
    ci, cj = cell // ny - offsets[a, 0], cell % ny - offsets[a, 1]  # where a forward came from
    inside = (ci >= 0) & (ci < nx) & (cj >= 0) & (cj < ny)
    before = ((ci * ny + cj) * HEADINGS + a)[inside]
    before = before[allowed[before]]
    nxt = np.concatenate([turned, before])
    nxt = np.sort(nxt[cost[nxt] == np.inf])
    frontier = nxt[np.r_[True, nxt[1:] != nxt[:-1]]] if len(nxt) else nxt
    cost[frontier] = level
  cost = cost.reshape(nx, ny, HEADINGS)
  cost.setflags(write=False)
  return cost


@functools.lru_cache(maxsize=16)
def _open_components(params: SceneParams, z: float) -> np.ndarray:
  centres = _centres(params, FILL_CELL)
  open_ = clearance(params, z, centres) > DRONE_RADIUS - FILL_CELL / math.sqrt(2)
  _, labels = cv2.connectedComponents(open_.astype(np.uint8), connectivity=8)
  labels[~open_] = -1
  labels.setflags(write=False)
  return labels


def disconnected(params: SceneParams, start: tuple[float, float], z: float, radius: float) -> bool:
  """True when no free path at height z joins the point `start` to the disk of `radius` around the
  platform centre: proof that the platform cannot be reached (see the module docstring)."""
  labels = _open_components(params, z)
  mine = labels[cell_of(*start, labels.shape, FILL_CELL)]
  if mine < 0:
    return True
  centres = _centres(params, FILL_CELL)
  near = np.hypot(centres[..., 0] - params.platform.x, centres[..., 1] - params.platform.y)
  return not np.any(labels[near < radius + FILL_CELL / math.sqrt(2)] == mine)
