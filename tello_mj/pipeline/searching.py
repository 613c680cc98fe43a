"""A searching oracle: labels that use only what the flight's camera has shown.

The optimal-path oracle (labeller.py) knows where the platform is from the first command. Where
the platform is out of view, a pilot that imitates it is asked to fly to a place it cannot know.
This oracle knows the room's walls and obstacles (a pilot sees them) but not the platform: it
keeps the set of platform positions still consistent with the flight's frames, and acts on it.

- Candidates: platform centres on a CANDIDATE_STEP grid whose square lies in the room clear of
  every obstacle and of the start. The true centre is not among them, so two rooms that differ
  only in where an unseen platform lies get the same commands until one of them shows it.
- Seen: a platform at a position shows when one of its VIEW_POINTS (a disk of points on its top)
  lies in the camera's field of view and no room geom is nearer along the ray from the lens. A
  frame that does not show the true platform rules out every candidate it would have shown.
- Commands, in order: a landed drone takes off. Once the platform has shown, the optimal-path
  oracle flies (it knows nothing the pilot has not seen). Before the first forward, the drone turns
  in place while a turn can show a candidate still open (at most once round), the way round that
  shows them all in fewer turns. Then each command minimises the mean over open candidates of the
  commands left to land on each (QMDP: the room's cost-to-go map per candidate,
  costmap.cost_to_go), ties broken by the nearest candidate; where that would turn straight back
  with nothing ruled out since (a mean of costs can cycle), it follows an exact search to the
  nearest open candidate until the open set changes. It lands before the platform has shown only
  on the last open candidate. Where every candidate is ruled out and the platform has not shown
  (the grid's points and the platform's differ at the edge of a view), or no exact path leads to
  any open one, the optimal-path oracle flies; `exhausted` says so.

Only single-view pinhole presets are supported (the default `fisheye`, `front`, `diagonal`,
`bottom`).
"""

import dataclasses
import math

import mujoco
import numpy as np

from tello_mj import actions
from tello_mj.oracle import costmap, labeller, planner
from tello_mj.oracle.planner import GOAL_RADIUS
from tello_mj.pipeline import flight
from tello_mj.sim import camera as cam
from tello_mj.sim import geometry, scene
from tello_mj.sim.config import CameraConfig
from tello_mj.sim.drone import WORLD_GROUPS, Drone

CANDIDATE_STEP = 0.15  # m between candidate platform centres
VIEW_RADII = (0.0, 0.14, 0.27)  # m: rings of points on a platform's top that count as showing it
VIEW_POINTS = np.array([(r * math.cos(a), r * math.sin(a)) for r in VIEW_RADII
                        for a in (np.arange(1 if r == 0 else 8) * math.pi / 4)])
FAR = 255  # stored cost of "no way" (the maps' inf)


def candidates(params: scene.SceneParams, step: float = CANDIDATE_STEP) -> np.ndarray:
  """(n, 2) platform centres (m) on a `step` grid whose square (yaw 0) lies in the room clear of
  every obstacle and of the drone's start."""
  room, half = params.room, params.room.platform_size / 2
  xs = np.arange(half, room.size[0] - half + 1e-9, step)
  ys = np.arange(half, room.size[1] - half + 1e-9, step)
  centres = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
  squares = geometry.footprint((0.0, 0.0), (half, half), 0.0)[None] + centres[:, None]  # (n, 4, 2), footprint's
  free = np.ones(len(centres), bool)
  for taken in [scene._obstacle_footprint(o) for o in params.obstacles] + [scene._start_footprint(room, params.start)]:
    free &= ~geometry.overlapping(squares, taken)
  return centres[free]


def _view(camera: CameraConfig, look) -> tuple[float, float, float]:
  """(tilt rad, tan of the half horizontal and vertical field of view) of a single pinhole view."""
  views = cam.check_preset(camera.preset)
  if len(views) != 1 or camera.preset in cam.FISHEYES:
    raise ValueError(f"the searching oracle supports single pinhole views, not preset {camera.preset!r}")
  v = views[0]
  tan_v = math.tan(math.radians(cam.vfov_from_dfov(v.dfov_deg + look.fov_deg)) / 2)
  return math.radians(v.tilt_deg + look.tilt_deg), tan_v * camera.width / camera.height, tan_v


def in_view(points: np.ndarray, lens: np.ndarray, yaw: float, view: tuple) -> np.ndarray:
  """(..., 36) bool: whether each point (..., 3) lies in the field of view of the lens at `lens`
  when the drone heads yaw + j * 10 deg (j = 0..35; the lens's own shift with a turn ignored)."""
  tilt, tan_h, tan_v = view
  yaws = yaw + actions.TURN_RAD * np.arange(36)
  d = points[..., None, :] - lens
  ahead = d[..., 0] * np.cos(yaws) + d[..., 1] * np.sin(yaws)  # along the heading
  left = -d[..., 0] * np.sin(yaws) + d[..., 1] * np.cos(yaws)
  depth = math.cos(tilt) * ahead - math.sin(tilt) * d[..., 2]
  up = math.sin(tilt) * ahead + math.cos(tilt) * d[..., 2]
  safe = np.where(depth > 1e-6, depth, 1.0)
  return (depth > 1e-6) & (np.abs(left) < tan_h * safe) & (np.abs(up) < tan_v * safe)


def unoccluded(drone: Drone, lens: np.ndarray, points: np.ndarray, platform_geom: int) -> np.ndarray:
  """(n,) bool: no visible room geom lies nearer than each point (n, 3) along the ray from the
  lens (a ray that meets the platform itself counts as clear: the platform shows there)."""
  d = points - lens
  length = np.linalg.norm(d, axis=1)
  n = len(points)
  if n == 0:
    return np.zeros(0, bool)
  vec = np.ascontiguousarray((d / length[:, None]).reshape(-1))
  geom, dist = np.zeros(n, np.int32), np.zeros(n)
  mujoco.mj_multiRay(drone.model, drone.data, lens, vec, WORLD_GROUPS, 1, drone._body, geom, dist, None, n,
                     float(length.max()) + 1.0)
  return (dist < 0) | (dist >= length - 0.01) | (geom == platform_geom)


def lens_position(drone: Drone) -> np.ndarray:
  return drone.data.cam_xpos[drone.model.camera("fpv").id].copy()


def shows(drone: Drone, params: scene.SceneParams, centres: np.ndarray, view: tuple) -> np.ndarray:
  """(n, 36) bool: whether a platform at each centre (n, 2) would show, the drone where it is,
  heading yaw + j * 10 deg (column 0: as it is now)."""
  lens = lens_position(drone)
  top = params.room.platform_thickness
  points = np.concatenate([centres[:, None, :] + VIEW_POINTS, np.full((len(centres), len(VIEW_POINTS), 1), top)],
                          axis=-1)
  clear = unoccluded(drone, lens, points.reshape(-1, 3), drone.model.geom("platform").id).reshape(points.shape[:2])
  return np.any(in_view(points, lens, drone.yaw, view) & clear[..., None], axis=1)


def _placed(params: scene.SceneParams, centre) -> scene.SceneParams:
  """The room with its platform moved to `centre` (x, y), yaw 0."""
  return dataclasses.replace(params, platform=scene.Pose2D(float(centre[0]), float(centre[1]), 0.0))


@dataclasses.dataclass
class _Belief:
  centres: np.ndarray  # (n, 2): candidates
  view: tuple  # the camera's, for this room's look (`_view`)
  open: np.ndarray  # (n,) bool: still consistent with every frame
  seen: bool = False
  exhausted: bool = False  # every candidate ruled out, the platform not shown
  moved: bool = False  # a forward was flown
  look: int | None = None  # the way round of the turns before the first forward
  looked: int = 0  # turns made so far
  maps: np.ndarray | None = None  # (n, nx, ny, 36) uint8 commands to land on each candidate (FAR: none)
  last: int | None = None  # the last command of the search, and the open candidates it saw
  last_open: int = 0
  target: int | None = None  # the candidate headed for after a turn back, while the open set holds
  target_open: int = 0
  skipped: set = dataclasses.field(default_factory=set)  # candidates no exact path leads to


class SearchingOracle(flight.Policy):
  """The searching oracle as a flight policy (see the module docstring): `label(obs)` gives the
  command and its set (the optimal set once the platform has shown, before that the commands of
  equal expected cost); calling it flies the command. Stateful: `reset()` starts a flight, and it
  must see every state of it (each call observes the frame)."""

  name = "searching-oracle"

  def __init__(self, camera: CameraConfig = CameraConfig(), radius: float = GOAL_RADIUS):
    self.camera, self.radius = camera, radius
    self._belief, self._plan, self._expect = None, [], None

  def reset(self) -> None:
    self._belief, self._plan, self._expect = None, [], None

  def __call__(self, obs: flight.Observation) -> int | None:
    return self.label(obs)[0]

  def label(self, obs: flight.Observation) -> tuple[int | None, int]:
    """The command and its set (5-bit mask); (None, 0) once the platform is known and no path
    leads to it (a learner flew somewhere it cannot be reached from)."""
    drone, params = obs.drone, obs.scene
    b = self._observe(drone, params)
    b.moved |= int(obs.prev_commands[0]) == actions.FORWARD  # (in DAgger a learner may have flown it)
    if not drone.flying:
      return actions.TAKEOFF, 1 << actions.TAKEOFF
    if b.seen or b.exhausted:
      return self._oracle(obs)
    if not b.moved:
      turn = self._look_around(drone, params)
      if turn is not None:
        return turn, 1 << turn
    step = self._qmdp(drone, params, b)
    return self._oracle(obs) if step is None else step

  @property
  def seen(self) -> bool:
    return self._belief is not None and self._belief.seen

  @property
  def exhausted(self) -> bool:
    return self._belief is not None and self._belief.exhausted

  def open_candidates(self) -> np.ndarray:
    """(k, 2) the centres still consistent with the flight's frames."""
    return self._belief.centres[self._belief.open]

  def _observe(self, drone: Drone, params: scene.SceneParams) -> _Belief:
    if self._belief is None:
      centres = candidates(params)
      self._belief = _Belief(centres, _view(self.camera, params.appearance), np.ones(len(centres), bool))
    b = self._belief
    if not (b.seen or b.exhausted):
      truth = np.array([[params.platform.x, params.platform.y]])
      if shows(drone, params, truth, b.view)[0, 0]:
        b.seen = True
      else:
        idx = np.flatnonzero(b.open)
        b.open[idx[shows(drone, params, b.centres[idx], b.view)[:, 0]]] = False
        b.exhausted = not b.open.any()
    return b

  def _oracle(self, obs: flight.Observation) -> tuple[int | None, int]:
    """The optimal-path oracle's command and set; (None, 0) where no path is left. Its plan holds
    while the commands flown are its own (in DAgger a learner may fly another)."""
    if self._expect != (obs.flight, obs.step, int(obs.prev_commands[0])) or not self._plan:
      path = flight.shortest_path(obs.drone, obs.scene, self.radius)
      if not path:
        return None, 0
      self._plan = list(path)
    mask = labeller.optimal_set(obs.drone, obs.scene, self._plan, self.radius)
    command = self._plan.pop(0)
    self._expect = (obs.flight, obs.step + 1, command)
    return command, mask

  def _look_around(self, drone: Drone, params: scene.SceneParams) -> int | None:
    """The turn towards the open candidates a turn in place can show, or None where none can."""
    b = self._belief
    if b.looked >= 36:
      return None
    idx = np.flatnonzero(b.open)
    by_turn = shows(drone, params, b.centres[idx], b.view)[:, 1:]  # j = 1..35
    showable = by_turn.any(axis=1)
    if not showable.any():
      return None
    if b.look is None:  # the way round is chosen once: a turn shifts the lens a little
      ccw = np.argmax(by_turn[showable], axis=1) + 1  # turns ccw (heading + j) until each shows
      cw = np.argmax(by_turn[showable][:, ::-1], axis=1) + 1  # turns cw (heading - j, j = 35 first)
      b.look = actions.CCW if (ccw.max(), ccw.min()) < (cw.max(), cw.min()) else actions.CW
    b.looked += 1  # (at most once round: see the top)
    return b.look

  def _qmdp(self, drone: Drone, params: scene.SceneParams, b: _Belief) -> tuple[int, int] | None:
    problem = planner.make_problem(drone, params, self.radius)
    if b.maps is None:
      yaw0 = round(problem.start_yaw - planner.TURN * problem.key_offset, 9)
      z = round(problem.start[2], 6)
      maps = []
      for centre in b.centres:
        m = costmap.cost_to_go.__wrapped__(_placed(params, centre), z, yaw0, self.radius)
        maps.append(np.where(np.isinf(m), FAR, np.minimum(m, FAR - 1)).astype(np.uint8))
      b.maps = np.stack(maps)
    open_ = np.flatnonzero(b.open)
    x, y, z = problem.start
    costs = {}
    for action, pose in planner.successors((x, y, z, 0, True), drone, problem):
      px, py, _, k, flying = pose
      if not flying:  # a landing ends the flight: 0 commands left on a candidate under it, else none
        near = np.hypot(b.centres[open_, 0] - px, b.centres[open_, 1] - py) < self.radius
        left = np.where(near, 0.0, np.inf)
      else:
        i, j = costmap.cell_of(px, py, b.maps.shape[1:3])
        left = b.maps[open_, i, j, (problem.key_offset + k) % 36].astype(float)
        left[left >= FAR] = np.inf
      costs[action] = left
    i, j = costmap.cell_of(x, y, b.maps.shape[1:3])
    here = b.maps[open_, i, j, problem.key_offset % 36]
    reachable = here < FAR  # candidates the map cannot reach from here are left out of the mean
    if not reachable.any():
      reachable[:] = True
    if len(open_) > 1:  # landing on one of several open candidates is a guess
      costs.pop(actions.LAND, None)
    turned_back = {actions.CW: actions.CCW, actions.CCW: actions.CW}
    if b.target is not None and (not b.open[b.target] or b.target_open != len(open_)):
      b.target = None  # the open set changed: back to the mean
    if b.target is None:
      score = {a: (float(np.mean(np.minimum(c[reachable], 2.0 * FAR))), float(np.min(c[reachable])))
               for a, c in costs.items()}
      action = min(score, key=lambda a: (score[a], a))
      if turned_back.get(action) != b.last or b.last_open != len(open_):
        b.last, b.last_open = action, len(open_)
        return action, sum(1 << a for a, v in score.items() if v[0] == score[action][0])
      # It would turn back with nothing learnt since: head for the nearest open candidate until
      # the open set changes (a mean of costs can send it round a cycle, and the map's cells can
      # promise a forward that the exact pose cannot fly; an exact search to one candidate cannot).
      b.target_open = len(open_)
    nearest = [int(c) for c in open_[np.argsort(np.where(reachable, here, FAR), kind="stable")]]
    held = [] if b.target is None else [b.target]  # the one headed for, then the nearest not yet given up
    for target in held + [c for c in nearest if c not in b.skipped and c != b.target]:
      path, _ = labeller.search(drone, _placed(params, b.centres[target]), self.radius)
      if path and (path[0] != actions.LAND or len(open_) == 1):
        b.target, b.last, b.last_open = target, path[0], len(open_)
        return path[0], 1 << path[0]
      b.skipped.add(target)  # no way there, or there without it showing: another one
    b.exhausted = True  # no open candidate left to head for: the optimal-path oracle flies
    return None
