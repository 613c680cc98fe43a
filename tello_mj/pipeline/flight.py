"""The one closed loop every flight runs, its policies, and the seed streams of the rooms.

`fly` loops observe -> policy -> execute from the pose the rig's drone is in until the drone has
landed, crashed, sent `max_commands` commands, or the policy gave up (returned None). Collection
(the oracle's path as a policy), evaluation, DAgger and the video all fly through it.

A *policy* is a picklable value with `reset()`, called at the start of every flight, and a call
`policy(observation) -> action index` (or None to end the flight) for every command. It may keep
state between the calls of one flight (a memory); `Policy` is a base with a no-op `reset`.

Rooms come from seed streams that never overlap: collection flight i draws from `[seed, i]`, test
flight k from `[seed, k, TEST_STREAM]`, validation flight k (for model choice) from
`[seed, k, VALIDATION_STREAM]`, and DAgger round r, flight k from `[seed, r, k, DAGGER_STREAM]`.
"""

import dataclasses
import math
import time
from typing import NamedTuple

import numpy as np

from tello_mj import actions
from tello_mj.oracle import labeller
from tello_mj.oracle.exact import exact_search
from tello_mj.oracle.planner import GOAL_RADIUS
from tello_mj.sim import scene
from tello_mj.sim.drone import CommandError, Drone
from tello_mj.sim.rig import Rig

TEST_STREAM = 0x7E57  # third seed word of test rooms (collection rooms have two)
VALIDATION_STREAM = 0x7A11  # third seed word of validation rooms
DAGGER_STREAM = 0xDA66  # fourth seed word of DAgger rooms
ROOM_STREAMS = {"test": TEST_STREAM, "validation": VALIDATION_STREAM}  # evaluation splits
MAX_REDRAWS = 1000  # rooms drawn for one flight before giving up
OUTCOMES = ("landed_on_platform", "crashed", "landed_outside", "did_not_land", "unreachable")
EXACT_BUDGET = 500_000  # nodes of the exact search where the fast one finds no path


def collection_rng(seed: int, index: int) -> np.random.Generator:
  return np.random.default_rng([seed, index])


def evaluation_rng(seed: int, index: int, split: str = "test") -> np.random.Generator:
  if split not in ROOM_STREAMS:
    raise ValueError(f"split must be one of {', '.join(ROOM_STREAMS)}, got {split!r}")
  return np.random.default_rng([seed, index, ROOM_STREAMS[split]])


def dagger_rng(seed: int, round_index: int, index: int) -> np.random.Generator:
  return np.random.default_rng([seed, round_index, index, DAGGER_STREAM])


def solvable_scene(rng: np.random.Generator, rig: Rig, what: str, max_redraws: int = MAX_REDRAWS,
                   place=None, radius: float = GOAL_RADIUS, appearance: str = "default", without: tuple = ()):
  """Draws rooms from `rng` into the rig (looks of the `appearance` mode, less the parts
  `without`), the drone placed by `place(params)` (default: landed at the start), until the oracle
  finds a path to a landing within `radius` of the platform centre: (params, optimal path,
  redraws). `what` names the flight in the error."""
  for redraws in range(max_redraws):
    params = scene.sample_scene(rig.stage.room, rng, appearance=appearance, without=without)
    rig.load(params, landed=place is None)
    if place is not None:
      place(params)
    path = shortest_path(rig.drone, params, radius)
    if path:
      return params, path, redraws
  raise RuntimeError(f"no scene with a path in {max_redraws} draws for {what}")


def shortest_path(drone: Drone, params: scene.SceneParams, radius: float = GOAL_RADIUS) -> list | None:
  """The labeller's path from the drone's pose to a landing within `radius` of the platform centre;
  where it finds none, the exact search's (within EXACT_BUDGET nodes). None when a flood fill proves
  there is no path, or neither search found one."""
  path, _ = labeller.search(drone, params, radius, guided=False)  # most rooms: no map, no proof
  if path:
    return path
  if labeller.map_says_unreachable(drone, params, radius) and labeller.proven_unreachable(drone, params, radius):
    return None  # (the proof costs ~5 ms: asked only where the room's map finds no way either)
  path, _ = labeller.guided_search(drone, params, radius)
  if not path and not labeller.proven_unreachable(drone, params, radius):
    path, _, _ = exact_search(drone, params, radius, max_nodes=EXACT_BUDGET)
  return path


def outcome(drone: Drone, params: scene.SceneParams, radius: float) -> str:
  """A flight's outcome from the drone's final state."""
  if drone.crashed:
    return "crashed"
  if drone.flying or drone.n_commands == 0:
    return "did_not_land"
  p = params.platform
  near = math.hypot(drone.position[0] - p.x, drone.position[1] - p.y) <= radius
  return "landed_on_platform" if near else "landed_outside"


# ----------------------------------------------------------------------------------------------
# Policies.


class Observation(NamedTuple):
  """What a policy gets before each command. Learned policies use the first three fields; the
  oracle plans on the privileged `drone` and `scene`; `flight` and `step` seed random policies."""

  image: np.ndarray  # (H, W) uint8 grey camera frame
  sensors: np.ndarray  # (3,) float32: height, distance from takeoff, commands since takeoff
  prev_commands: np.ndarray  # (2,) int: last command sent, the one before (-1: none)
  flight: int
  step: int
  drone: Drone
  scene: scene.SceneParams


class Policy:
  """Base of flight policies: `reset()` starts a flight (a no-op here), a call picks a command."""

  name = "policy"

  def reset(self) -> None:
    pass

  def __call__(self, obs: Observation) -> int | None:
    raise NotImplementedError


class OraclePolicy(Policy):
  """The optimal-path search itself: plans at a flight's start, then follows the plan; it plans
  again when the plan runs out or a step was not its own (a wrapper acted instead). Where the fast
  search finds no path, the exact one (oracle.exact) plans; with no path at all it lands."""

  name = "oracle"

  def __init__(self):
    self._plan, self._expect = [], None

  def reset(self) -> None:
    self._plan, self._expect = [], None

  def __call__(self, obs: Observation) -> int:
    if self._expect != (obs.flight, obs.step) or not self._plan:  # (a wrapper may skip it)
      path = shortest_path(obs.drone, obs.scene)
      self._plan = list(path) if path else [actions.LAND]
    self._expect = (obs.flight, obs.step + 1)
    return self._plan.pop(0)


class RandomPolicy(Policy):
  """Uniform over the five commands, from rng([seed, flight, step]): a floor for comparisons."""

  name = "random"

  def __init__(self, seed: int = 0):
    self.seed = seed

  def __call__(self, obs: Observation) -> int:
    return int(np.random.default_rng([self.seed, obs.flight, obs.step]).integers(actions.N_ACTIONS))


class PathPolicy(Policy):
  """Flies a given command list, one command a step (collection flies the oracle's path)."""

  name = "path"

  def __init__(self, path):
    self.path = list(path)

  def __call__(self, obs: Observation) -> int | None:
    return self.path[obs.step] if obs.step < len(self.path) else None


# ----------------------------------------------------------------------------------------------
# The loop.


@dataclasses.dataclass
class FlightLog:
  """What one flight saw and did; row i is the state before command i."""

  images: np.ndarray  # (n, H, W) uint8 (empty when the images were not kept)
  sensors: np.ndarray  # (n, 3) float32
  prev_commands: np.ndarray  # (n, 2) int8
  actions: np.ndarray  # (n,) int8
  accepted: np.ndarray  # (n,) bool: False for a command the SDK refused (a no-op that counts)
  poses: np.ndarray  # (n + 1, 5) x, y, z, yaw, flying before each command and after the last
  ended: str  # "landed", "crashed", "limit" (max_commands sent) or "abandoned" (policy gave up)
  seconds: dict  # time in "render", "policy" and "fly"

  def __len__(self) -> int:
    return len(self.actions)


def _pose(drone: Drone) -> tuple:
  return (*drone.position, drone.yaw, float(drone.flying))


def command(drone: Drone, action: int) -> tuple[bool, str | None]:
  """Sends one command of the action table: (accepted, how the flight ended or None).

  A command the SDK refuses (forward before takeoff) is a no-op that still counts; a flight ends
  with a crash, or with a `land` the drone carried out.
  """
  try:
    drone.execute(action)
    accepted = True
  except CommandError:
    accepted = False
  if drone.crashed:
    return accepted, "crashed"
  if accepted and action == actions.LAND:
    return accepted, "landed"
  return accepted, None


def steps(rig: Rig, params: scene.SceneParams, max_commands: int, flight: int = 0, observers=(),
          keep_images: bool = True, seconds: dict | None = None):
  """The loop of `fly` as a generator: yields the Observation before each command, is sent the
  command (None ends the flight) and returns the FlightLog. Whoever sends the commands adds the
  time it took them to `seconds["policy"]` (`seconds`: the dict that becomes FlightLog.seconds;
  a fresh one when None); `fly` and `lockstep` do."""
  drone, camera = rig.drone, rig.camera
  h, w = camera.config.height, camera.config.width
  images, sensors, prevs, taken, accepted, poses = [], [], [], [], [], [_pose(drone)]
  if seconds is None:
    seconds = {}
  for stage in ("render", "policy", "fly"):
    seconds.setdefault(stage, 0.0)
  prev = actions.first_previous(drone.n_commands)
  ended = "limit"
  for step in range(max_commands):
    t0 = time.perf_counter()
    image = camera.render(drone.data)
    state = drone.sensors()
    seconds["render"] += time.perf_counter() - t0
    action = yield Observation(image, state, np.array(prev), flight, step, drone, params)
    if action is None:
      ended = "abandoned"
      break
    t2 = time.perf_counter()
    action = int(action)
    ok, end = command(drone, action)
    seconds["fly"] += time.perf_counter() - t2
    if keep_images:
      images.append(image)
    sensors.append(state)
    prevs.append(prev)
    taken.append(action)
    accepted.append(ok)
    poses.append(_pose(drone))
    prev = actions.push(prev, action)
    for observer in observers:
      observer(step, action, ok, drone)
    if end is not None:
      ended = end
      break
  return FlightLog(images=np.array(images, np.uint8).reshape(-1, h, w) if keep_images
                   else np.zeros((0, h, w), np.uint8),
                   sensors=np.array(sensors, np.float32).reshape(-1, 3),
                   prev_commands=np.array(prevs, np.int8).reshape(-1, actions.N_PREV),
                   actions=np.array(taken, np.int8), accepted=np.array(accepted, bool),
                   poses=np.array(poses, float).reshape(-1, 5), ended=ended, seconds=seconds)


def drive(flight_steps, policy, seconds: dict):
  """Runs a generator of observations (`steps`, or one that wraps it) to its end, `policy`
  choosing every command, its time added to `seconds["policy"]`: the generator's return value."""
  try:
    obs = next(flight_steps)
    while True:
      t0 = time.perf_counter()
      action = policy(obs)
      seconds["policy"] = seconds.get("policy", 0.0) + time.perf_counter() - t0
      obs = flight_steps.send(action)
  except StopIteration as stop:
    return stop.value


def fly_alone(make, policy):
  """One flight flown alone: `policy` reset, then choosing every command of `make(seconds)` (a
  generator of observations: `steps`, or one that wraps it; `seconds` the dict its times go
  into); returns the generator's result."""
  if hasattr(policy, "reset"):
    policy.reset()
  seconds = {}
  return drive(make(seconds), policy, seconds)


def fly(rig: Rig, params: scene.SceneParams, policy, max_commands: int, flight: int = 0,
        observers=(), keep_images: bool = True) -> FlightLog:
  """Flies the rig's drone in the loaded room `params` from where it is, with `policy`.

  Args:
    policy: see the module docstring; `reset()` is called first.
    max_commands: the command limit.
    flight: the flight's index, passed on in every Observation.
    observers: each called as observer(step, action, accepted, drone) after every command.
    keep_images: False leaves FlightLog.images empty (evaluation does not need them).
  """
  return fly_alone(lambda seconds: steps(rig, params, max_commands, flight, observers, keep_images, seconds), policy)
