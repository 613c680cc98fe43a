"""Fast optimal-path labeller: the reference BFS of planner.py, one whole BFS level at a time.

Same lattice, same keys, same first-come deduplication in the same FIFO order and the same ray
casts, so it returns exactly the reference's path and node count. It is faster because keys, moves
and deduplication are numpy array operations over a whole level, and a move's ray is cast only when
the move would otherwise win an unvisited key (a blocked winner hands its key to the next in line).
"""

import math

import mujoco
import numpy as np

from tello_mj.actions import CCW, CW, FORWARD, LAND, N_ACTIONS, TAKEOFF
from tello_mj.oracle import planner
from tello_mj.oracle.planner import CELL, GOAL_RADIUS, STEP
from tello_mj.sim.drone import CLEARANCE_GROUPS, Drone
from tello_mj.sim.scene import SceneParams

SMALL_LEVEL = 32  # levels with fewer poses are expanded node by node (measured faster)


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
    ray, m, d, groups, gid = mujoco.mj_ray, self.model, self.data, CLEARANCE_GROUPS, self._gid
    out = np.array([ray(m, d, o, v, groups, 1, -1, gid) for o, v in zip(origins, directions)])
    out[out < 0] = np.inf
    return out


def fast_bfs(drone: Drone, params: SceneParams, max_nodes: int = 1_000_000, max_length: int | None = None):
  """Same contract and same answer as `planner.reference_bfs`: (path or None, nodes expanded).

  max_length: give up (None) on paths longer than this many commands.
  """
  return _Search(drone, params).run(max_nodes, max_length)


def optimal_set(drone: Drone, params: SceneParams, path: list[int] | None = None) -> int:
  """5-bit mask of the commands that start an optimal path from the drone's state (bit a = action a).

  A command is optimal when it is allowed, its move is clear, and the shortest path from where it
  leads is one command shorter than the shortest path from here; ties are common (cw or ccw when
  the platform is behind, turn-then-forward or forward-then-turn). `path`, the optimal path from
  here when already known, saves a search. 0 when the platform cannot be reached.
  """
  if path is None:
    path, _ = fast_bfs(drone, params)
  if not path:
    return 0
  if len(path) == 1:
    return 1 << LAND  # a landing ends the flight: it is optimal only on the platform
  if not drone.flying:
    return 1 << TAKEOFF  # the only command a landed drone has
  mask = 1 << path[0]
  position, yaw = drone.position.copy(), drone.yaw
  try:
    for action in (FORWARD, CW, CCW):
      if action == path[0]:
        continue
      if action == FORWARD:
        if not drone.path_clear((STEP, 0.0, 0.0), position, yaw):
          continue
        drone.teleport(position + STEP * np.array([math.cos(yaw), math.sin(yaw), 0.0]), yaw)
      else:
        drone.teleport(position, yaw + (planner.TURN if action == CCW else -planner.TURN))
      rest, _ = fast_bfs(drone, params, max_length=len(path) - 1)
      if rest is not None and len(rest) <= len(path) - 1:  # (a suffix of a BFS path can be beaten)
        mask |= 1 << action
  finally:
    drone.teleport(position, yaw)
  return mask


class _Search:
  """State of one level-synchronous search; see the module docstring."""

  def __init__(self, drone: Drone, params: SceneParams):
    self.problem = problem = planner.make_problem(drone, params)
    room = params.room.size
    self.shape = (int(room[0] / CELL) + 2, int(room[1] / CELL) + 2, int(room[2] / CELL) + 2, 36, 2)
    self.visited = np.zeros(int(np.prod(self.shape)), bool)
    self.heads = np.array(problem.headings)
    self.heads3 = np.c_[self.heads, np.zeros(36)]
    self.drone = drone
    self.rays = _Rays(drone)

  def keys(self, p: np.ndarray, k: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Flat visited index of poses: cells of p (n, 3), heading key of k, flying flag f."""
    s = self.shape
    # Blocked forward candidates may lie outside the room: clipped, they can only share a key
    # with poses at the wall, and they never win one (their ray fails).
    cells = np.clip(np.floor(p / CELL).astype(np.int64), 0, np.array(s[:3]) - 1)
    yk = (self.problem.key_offset + k) % 36
    return (((cells[:, 0] * s[1] + cells[:, 1]) * s[2] + cells[:, 2]) * 36 + yk) * 2 + f

  def run(self, max_nodes: int, max_length: int | None = None):
    problem = self.problem
    gx, gy = problem.goal
    pos = np.array([problem.start])
    k = np.zeros(1, np.int64)
    fly = np.array([problem.start_flying])
    self.visited[self.keys(pos, k, fly.astype(np.int64))] = True
    levels = []  # per depth: (parent index in the previous level, action)
    expanded = 0
    while len(pos) and expanded < max_nodes:
      if max_length is not None and len(levels) + 1 > max_length:
        break  # any path from here on has more than max_length commands
      near = np.flatnonzero(fly & ((pos[:, 0] - gx) ** 2 + (pos[:, 1] - gy) ** 2 < GOAL_RADIUS**2))
      if len(near):  # the first such node in FIFO order lands on the platform next
        return _backtrack(levels, int(near[0])) + [LAND], expanded + int(near[0]) + 1
      expanded += len(pos)
      level = self._level_small if len(pos) < SMALL_LEVEL else self._level
      parent, action, pos, k, fly = level(pos, k, fly)
      levels.append((parent, action))
    return None, expanded

  def _level_small(self, pos, k, fly):
    """`_level` node by node, in the reference's order: cheaper than array operations for a few
    nodes (a search's first levels). The same floating-point operations, keys and rays."""
    p, s, visited, ray = self.problem, self.shape, self.visited, self.drone.ray
    off, h = p.key_offset, p.takeoff_height

    def key(x, y, z, kk, f):  # clipped as in `keys`
      cx, cy, cz = (min(max(math.floor(v / CELL), 0), n - 1) for v, n in ((x, s[0]), (y, s[1]), (z, s[2])))
      return (((cx * s[1] + cy) * s[2] + cz) * 36 + (off + kk) % 36) * 2 + f

    out = []  # (parent, action, x, y, z, k, flying)
    for i in range(len(pos)):
      x, y, z = pos[i].tolist()
      ki = int(k[i])
      if not fly[i]:
        nk = key(x, y, z + h, ki, 1)
        if not visited[nk]:
          if ray(pos[i], planner.UP) > h:
            visited[nk] = True
            out.append((i, TAKEOFF, x, y, z + h, ki, True))
        continue
      c, sn = p.headings[ki]
      fx, fy = x + STEP * c, y + STEP * sn
      nk = key(fx, fy, z, ki, 1)
      if not visited[nk]:
        if ray(pos[i], p.headings[ki] + (0.0,)) > STEP:
          visited[nk] = True
          out.append((i, FORWARD, fx, fy, z, ki, True))
      for action, kk in ((CW, (ki - 1) % 36), (CCW, (ki + 1) % 36)):
        nk = key(x, y, z, kk, 1)
        if not visited[nk]:
          visited[nk] = True
          out.append((i, action, x, y, z, kk, True))
    if not out:
      empty = np.zeros(0, np.int64)
      return empty, empty, np.zeros((0, 3)), empty, np.zeros(0, bool)
    cols = list(zip(*out))
    return (np.array(cols[0], np.int64), np.array(cols[1], np.int64), np.array(cols[2:5]).T.copy(),
            np.array(cols[5], np.int64), np.array(cols[6], bool))

  def _level(self, pos, k, fly):
    """The next level in FIFO order: (parent, action, position, heading, flying) of each new pose."""
    n = len(pos)
    c_pos = np.repeat(pos[:, None, :], N_ACTIONS, axis=1)  # (n, 5, 3)
    c_k = np.repeat(k[:, None], N_ACTIONS, axis=1)
    c_k[:, CW], c_k[:, CCW] = (k - 1) % 36, (k + 1) % 36
    c_fly = np.ones((n, N_ACTIONS), np.int64)
    c_pos[:, TAKEOFF, 2] += self.problem.takeoff_height
    c_pos[:, FORWARD, :2] += STEP * self.heads[k]
    exists = np.zeros((n, N_ACTIONS), bool)
    exists[:, TAKEOFF] = ~fly
    exists[:, FORWARD:] = fly[:, None]  # landings end the search (planner.py): goal or dead end
    flat = np.flatnonzero(exists.reshape(-1))
    keys = self.keys(c_pos.reshape(-1, 3)[flat], c_k.reshape(-1)[flat], c_fly.reshape(-1)[flat])
    fresh = ~self.visited[keys]
    flat, keys = flat[fresh], keys[fresh]
    chosen = self._first_valid(flat, keys, pos, k)
    self.visited[keys[chosen]] = True
    winners = flat[chosen]
    parent, action = winners // N_ACTIONS, winners % N_ACTIONS
    return parent, action, c_pos[parent, action], c_k[parent, action], c_fly[parent, action] == 1

  def _first_valid(self, flat, keys, pos, k) -> np.ndarray:
    """Indices into flat/keys of the FIFO-first valid candidate of each key.

    Turns are always valid; takeoffs and forwards need a ray, which is cast only for
    the candidate that would win its key, round after round while winners turn out blocked.
    """
    action = flat % N_ACTIONS
    node = flat // N_ACTIONS
    known = (action != TAKEOFF) & (action != FORWARD)
    valid = known.copy()
    by_key = np.argsort(keys, kind="stable")  # key groups, FIFO order inside each (flat ascends)
    sorted_keys = keys[by_key]
    while True:
      keep = known[by_key] <= valid[by_key]  # drop the ones known to be blocked
      alive, alive_keys = by_key[keep], sorted_keys[keep]
      first = np.empty(len(alive), bool)
      first[:1] = True
      np.not_equal(alive_keys[1:], alive_keys[:-1], out=first[1:])
      winners = alive[first]
      ask = winners[~known[winners]]
      if not len(ask):
        return np.sort(winners)
      up = action[ask] == TAKEOFF
      directions = self.heads3[k[node[ask]]]
      directions[up] = (0.0, 0.0, 1.0)
      dist = self.rays.cast(pos[node[ask]], directions)
      known[ask] = True
      valid[ask] = np.where(up, dist > self.problem.takeoff_height, dist > STEP)


def _backtrack(levels: list, index: int) -> list[int]:
  path = []
  for parent, action in reversed(levels):
    path.append(int(action[index]))
    index = int(parent[index])
  return path[::-1]
