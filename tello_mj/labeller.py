"""Fast optimal-path labeller: the reference BFS of planner.py, one whole BFS level at a time.

Same lattice, same keys, same first-come deduplication in the same FIFO order and the same ray
casts, so it returns exactly the reference's path and node count. It is faster because keys, moves
and deduplication are numpy array operations over a whole level and rays are cast only for moves
into unvisited keys.
"""

import math

import mujoco
import numpy as np

from tello_mj import planner
from tello_mj.drone import CLEARANCE_GROUPS, Drone
from tello_mj.planner import CCW, CELL, CW, FORWARD, GOAL_RADIUS, LAND, STEP, TAKEOFF
from tello_mj.scene import CLEARANCE_TOL, SceneParams

N_ACTIONS = 5


class _Rays:
  """Ray casts against the grown room for many (origin, direction) pairs.

  A loop of `mj_ray`: measured here, `mj_multiRay` costs ~30 us a call in a 10-obstacle room (it
  prepares every geom's bounds for its fan of rays) against ~1.2 us for one `mj_ray`.
  """

  def __init__(self, drone: Drone):
    self.model, self.data = drone.model, drone.data
    self._gid = np.zeros(1, np.int32)

  def cast(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """(n,) distances (inf for no hit) of rays from origins[i] (n, 3) along directions[i] (n, 3)."""
    out = np.empty(len(directions))
    ray, m, d, groups, gid = mujoco.mj_ray, self.model, self.data, CLEARANCE_GROUPS, self._gid
    for i, (origin, direction) in enumerate(zip(origins, directions)):
      out[i] = ray(m, d, origin, direction, groups, 1, -1, gid)
    out[out < 0] = np.inf
    return out


def fast_bfs(drone: Drone, params: SceneParams, max_nodes: int = 1_000_000):
  """Same contract and same answer as `planner.reference_bfs`: (path or None, nodes expanded)."""
  problem = planner.make_problem(drone, params)
  room = params.room.size
  shape = (int(room[0] / CELL) + 2, int(room[1] / CELL) + 2, int(room[2] / CELL) + 2, 36, 2)
  visited = np.zeros(int(np.prod(shape)), bool)
  heads = np.array(problem.headings)
  heads3 = np.c_[heads, np.zeros(36)]
  gx, gy = problem.goal
  rays = _Rays(drone)

  def keys(p, k, f):
    cells = np.floor(p / CELL).astype(np.int64)
    yk = (problem.key_offset + k) % 36
    return (((cells[:, 0] * shape[1] + cells[:, 1]) * shape[2] + cells[:, 2]) * 36 + yk) * 2 + f

  pos = np.array([problem.start])
  k = np.zeros(1, np.int64)
  fly = np.array([problem.start_flying])
  # A pose and the rotations made from it share one position, so they share its downward ray:
  # `pid` names positions, `drops` caches their ray (nan until cast).
  pid = np.zeros(1, np.int64)
  drops = np.full(1024, np.nan)
  n_pids = 1
  visited[keys(pos, k, fly.astype(np.int64))] = True
  levels = []  # per depth: (parent index in the previous level, action)
  expanded = 0
  while len(pos) and expanded < max_nodes:
    n = len(pos)
    near = fly & ((pos[:, 0] - gx) ** 2 + (pos[:, 1] - gy) ** 2 < GOAL_RADIUS**2)
    if near.any():  # the first such node in FIFO order lands on the platform next
      return _backtrack(levels, int(np.flatnonzero(near)[0])) + [LAND], expanded + int(np.flatnonzero(near)[0]) + 1
    expanded += n
    cand_pos = np.repeat(pos[:, None, :], N_ACTIONS, axis=1)  # (n, 5, 3)
    cand_k = np.repeat(k[:, None], N_ACTIONS, axis=1)
    cand_k[:, CW] = (k - 1) % 36
    cand_k[:, CCW] = (k + 1) % 36
    cand_fly = np.ones((n, N_ACTIONS), np.int64)
    cand_fly[:, LAND] = 0
    cand_pos[:, TAKEOFF, 2] += problem.takeoff_height
    cand_pos[:, FORWARD, :2] += STEP * heads[k]
    exists = np.zeros((n, N_ACTIONS), bool)
    exists[:, TAKEOFF] = ~fly
    exists[:, LAND:] = fly[:, None]
    # Keys of every move that needs no ray to place; drop those already visited before casting.
    cand_keys = np.full((n, N_ACTIONS), -1, np.int64)
    placed = exists.copy()
    placed[:, LAND] = False
    cand_keys[placed] = keys(cand_pos[placed], cand_k[placed], cand_fly[placed])
    fresh = placed & ~visited[np.maximum(cand_keys, 0)]
    # Rays: up for fresh takeoffs, down for every landing (needed to place it), along the heading
    # for fresh forwards.
    up_nodes = np.flatnonzero(fresh[:, TAKEOFF])
    flying_nodes = np.flatnonzero(fly)
    unknown = np.isnan(drops[pid[flying_nodes]])
    _, first_of_pid = np.unique(pid[flying_nodes[unknown]], return_index=True)
    down_nodes = flying_nodes[unknown][first_of_pid]
    fwd_nodes = np.flatnonzero(fresh[:, FORWARD])
    nodes = np.concatenate([up_nodes, down_nodes, fwd_nodes])
    kinds = np.concatenate([np.full(len(up_nodes), TAKEOFF), np.full(len(down_nodes), LAND),
                            np.full(len(fwd_nodes), FORWARD)])
    directions = np.zeros((len(nodes), 3))
    directions[kinds == TAKEOFF, 2] = 1.0
    directions[kinds == LAND, 2] = -1.0
    directions[kinds == FORWARD] = heads3[k[nodes[kinds == FORWARD]]]
    dist = rays.cast(pos[nodes], directions)
    up = nodes[kinds == TAKEOFF]
    fresh[up[dist[kinds == TAKEOFF] <= problem.takeoff_height], TAKEOFF] = False
    fwd = nodes[kinds == FORWARD]
    fresh[fwd[dist[kinds == FORWARD] <= STEP], FORWARD] = False
    drops[pid[nodes[kinds == LAND]]] = dist[kinds == LAND]
    down = flying_nodes
    cand_pos[down, LAND, 2] -= np.maximum(0.0, drops[pid[down]] - CLEARANCE_TOL)
    cand_keys[down, LAND] = keys(cand_pos[down, LAND], cand_k[down, LAND], cand_fly[down, LAND])
    fresh[down, LAND] = ~visited[cand_keys[down, LAND]]
    # First come, first served, in FIFO order (node-major, action-minor).
    flat = np.flatnonzero(fresh.reshape(-1))
    _, first = np.unique(cand_keys.reshape(-1)[flat], return_index=True)
    chosen = flat[np.sort(first)]
    parent, action = chosen // N_ACTIONS, chosen % N_ACTIONS
    visited[cand_keys.reshape(-1)[chosen]] = True
    levels.append((parent, action))
    pos = cand_pos[parent, action]
    k = cand_k[parent, action]
    fly = cand_fly[parent, action].astype(bool)
    turned = (action == CW) | (action == CCW)
    pid = pid[parent]
    n_new = int((~turned).sum())
    pid[~turned] = np.arange(n_pids, n_pids + n_new)
    n_pids += n_new
    if n_pids > len(drops):
      drops = np.r_[drops, np.full(max(n_pids, len(drops)), np.nan)]
  return None, expanded


def _backtrack(levels: list, index: int) -> list[int]:
  path = []
  for parent, action in reversed(levels):
    path.append(int(action[index]))
    index = int(parent[index])
  return path[::-1]
