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
PAD = 5  # cells of padding around the cost-to-go grid: more than a forward's offset (4)


def clearance(params: SceneParams, z: float, xy: np.ndarray) -> np.ndarray:
  """(...) distance (m) from the points xy (..., 2) at height z to the nearest wall or obstacle
  that a drone centred there could touch (0 inside one)."""
  out = _wall_distance(params, xy)
  for o in _in_the_way(params, z):
    out = np.minimum(out, _distance(o, xy))
  return out


def _wall_distance(params: SceneParams, xy: np.ndarray) -> np.ndarray:
  """(...) distance (m) from the points xy (..., 2) to the nearest wall."""
  sx, sy, _ = params.room.size
  x, y = xy[..., 0], xy[..., 1]
  return np.minimum(np.minimum(x, sx - x), np.minimum(y, sy - y))


def _in_the_way(params: SceneParams, z: float) -> list:
  """The obstacles a drone centred at height z could touch (the lower ones it flies over)."""
  return [o for o in params.obstacles if z - DRONE_HALF_HEIGHT < o.size[2]]


def _distance(o, xy: np.ndarray) -> np.ndarray:
  """(...) horizontal distance (m) from the points xy (..., 2) to obstacle o's footprint."""
  dx, dy = xy[..., 0] - o.x, xy[..., 1] - o.y
  c, s = math.cos(o.yaw), math.sin(o.yaw)
  lx = np.maximum(np.abs(c * dx + s * dy) - o.size[0] / 2, 0.0)
  ly = np.maximum(np.abs(-s * dx + c * dy) - o.size[1] / 2, 0.0)
  return np.hypot(lx, ly)


def _window(x: float, y: float, reach: float, cell: float) -> tuple[slice, slice]:
  """The cells of a `cell` grid whose centres may lie within `reach` of (x, y) (a superset)."""
  return tuple(slice(max(0, math.floor((v - reach) / cell) - 1), math.ceil((v + reach) / cell) + 1) for v in (x, y))


def free_cells(params: SceneParams, z: float, cell: float, threshold: float) -> np.ndarray:
  """(nx, ny) bool: the centres of a grid of `cell` squares whose clearance at height z exceeds
  `threshold` (m). Equal to `clearance(params, z, centres) > threshold`; each obstacle is measured
  only in the window of cells within its reach, where it can change the answer."""
  centres = _centres(params, cell)
  free = _wall_distance(params, centres) > threshold
  for o in _in_the_way(params, z):
    reach = math.hypot(o.size[0], o.size[1]) / 2 + threshold  # farther centres stay as they are
    window = _window(o.x, o.y, reach, cell)
    free[window] &= _distance(o, centres[window]) > threshold
  return free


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
  free = free_cells(params, z, MAP_CELL, DRONE_RADIUS)
  offsets = forward_offsets(yaw0)
  assert np.abs(offsets).max() < PAD
  # States (cell, heading) index a grid padded by PAD cells: a forward's start is its end less one
  # offset per heading, and a padded cell is never free, so no move wraps onto another row.
  px, py = nx + 2 * PAD, ny + 2 * PAD
  padded = np.zeros((px, py), bool)
  padded[PAD:-PAD, PAD:-PAD] = free
  # allowed[state]: a forward from there (start, middle and end centres free).
  allowed = np.zeros((px, py, HEADINGS), bool)
  for a, ((di, dj), (hi, hj)) in enumerate(zip(offsets, forward_offsets(yaw0, 0.5))):
    end = padded[PAD + di:PAD + di + nx, PAD + dj:PAD + dj + ny]
    middle = padded[PAD + hi:PAD + hi + nx, PAD + hj:PAD + hj + ny]
    allowed[PAD:-PAD, PAD:-PAD, a] = free & end & middle
  allowed = allowed.reshape(-1)
  shift = (offsets[:, 0] * py + offsets[:, 1]) * HEADINGS

  cost = np.full(px * py * HEADINGS, np.inf)
  gx, gy = params.platform.x, params.platform.y
  goal = np.zeros((px, py), bool)
  goal[PAD:-PAD, PAD:-PAD] = free & (np.hypot(centres[..., 0] - gx, centres[..., 1] - gy) < radius)
  frontier = np.flatnonzero(np.repeat(goal.reshape(-1), HEADINGS))
  cost[frontier] = 1  # land
  stamp = np.zeros(len(cost), np.int64)  # dedups a level without sorting it
  level = 1
  while len(frontier):
    level += 1
    a = frontier % HEADINGS
    left = np.where(a == HEADINGS - 1, frontier - (HEADINGS - 1), frontier + 1)  # a cw turn came from here
    right = np.where(a == 0, frontier + (HEADINGS - 1), frontier - 1)  # a ccw turn came from here
    before = frontier - shift[a]  # where a forward came from
    nxt = np.concatenate([left, right, before[allowed[before]]])
    nxt = nxt[cost[nxt] == np.inf]
    order = np.arange(len(nxt))
    stamp[nxt] = order
    frontier = nxt[stamp[nxt] == order]  # each state once: its last entry
    cost[frontier] = level
  cost = np.ascontiguousarray(cost.reshape(px, py, HEADINGS)[PAD:-PAD, PAD:-PAD])
  cost.setflags(write=False)
  return cost


@functools.lru_cache(maxsize=16)
def _open_components(params: SceneParams, z: float) -> np.ndarray:
  open_ = free_cells(params, z, FILL_CELL, DRONE_RADIUS - FILL_CELL / math.sqrt(2))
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
  reach, (gx, gy) = radius + FILL_CELL / math.sqrt(2), (params.platform.x, params.platform.y)
  window = _window(gx, gy, reach, FILL_CELL)  # the cells that can touch the goal disk
  centres = _centres(params, FILL_CELL)[window]
  near = np.hypot(centres[..., 0] - gx, centres[..., 1] - gy) < reach
  return not np.any(labels[window][near] == mine)
