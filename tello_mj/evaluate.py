"""Closed-loop test flights: a policy flies the drone from its landed start in random scenes.

Flight k flies scene k of the evaluation seed: scenes are drawn from
`np.random.default_rng([seed, k, EVAL_STREAM])` and redrawn from the same stream until the optimal-
path search finds a path. The extra word keeps test scenes apart from collection scenes (collection
flight i draws from `[seed, i]`), so a model is never tested on the rooms it was trained in. The same
seed gives the same scenes to every policy, so policies compare flight by flight.

A flight loops observe -> policy -> execute until the drone has landed, crashed, or
`max_commands` commands were sent. A command the SDK refuses (forward before takeoff, takeoff while
flying) is a no-op that still counts.
"""

import dataclasses
import functools
import math
import time
from typing import NamedTuple

import numpy as np

from tello_mj import parallel, scene
from tello_mj.config import CameraConfig, DroneConfig, RoomConfig
from tello_mj.drone import ACTIONS, CommandError, Drone
from tello_mj.labeller import fast_bfs
from tello_mj.rig import Rig
from tello_mj.stage import Stage

EVAL_STREAM = 0x7E57  # third seed word of test scenes (collection scenes have two)
OUTCOMES = ("landed_on_platform", "crashed", "landed_outside", "did_not_land")
LAND = ACTIONS.index("land")


@dataclasses.dataclass(frozen=True)
class EvalConfig:
  """Everything that determines an evaluation's flights (the policy aside)."""

  flights: int
  seed: int = 0
  camera: CameraConfig = CameraConfig()
  room: RoomConfig = RoomConfig()
  drone: DroneConfig = DroneConfig()
  max_commands: int = 100
  platform_radius: float = 0.30  # landed within this horizontal distance (m) of the centre
  max_redraws: int = 1000

  def __post_init__(self):
    if self.flights <= 0:
      raise ValueError(f"flights must be positive, got {self.flights}")
    if self.seed < 0:
      raise ValueError(f"seed must be >= 0, got {self.seed}")
    if self.max_commands <= 0:
      raise ValueError(f"max_commands must be positive, got {self.max_commands}")

  def to_dict(self) -> dict:
    return dataclasses.asdict(self)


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


# ----------------------------------------------------------------------------------------------
# Policies the evaluator ships with. A policy is any callable Observation -> action index; to run in
# worker processes it must be made by a picklable factory (a class or functools.partial).


class OraclePolicy:
  """The optimal-path search itself: plans from the current state, then follows the plan."""

  name = "oracle"

  def __init__(self):
    self._plan, self._expect = [], None

  def __call__(self, obs: Observation) -> int:
    if self._expect != (obs.flight, obs.step) or not self._plan:
      path, _ = fast_bfs(obs.drone, obs.scene)
      self._plan = list(path) if path else [LAND]
    self._expect = (obs.flight, obs.step + 1)
    return self._plan.pop(0)


class RandomPolicy:
  """Uniform over the five commands, from rng([seed, flight, step]): a floor for comparisons."""

  name = "random"

  def __init__(self, seed: int = 0):
    self.seed = seed

  def __call__(self, obs: Observation) -> int:
    return int(np.random.default_rng([self.seed, obs.flight, obs.step]).integers(len(ACTIONS)))


class ModelPolicy:
  """A trained model (train_jax run directory) as an evaluator policy."""

  def __init__(self, directory, camera: str | None = None):
    from train_jax.policy import Policy  # JAX loads only where a model flies
    self.policy = Policy(directory, camera=camera)
    self.name = str(directory)

  def __call__(self, obs: Observation) -> int:
    return self.policy(obs.image, obs.sensors, obs.prev_commands)


# ----------------------------------------------------------------------------------------------
# Flights.


def solvable_scene(rng: np.random.Generator, room, drone: Drone, stage: Stage, max_redraws: int,
                   what: str):
  """Draws scenes from `rng` into `stage`, the drone landed at the start, until the search finds a
  path: (params, optimal path, redraws). `what` names the flight in the error."""
  for redraws in range(max_redraws):
    params = scene.sample_scene(room, rng)
    stage.load(params)
    drone.reset(scene.start_position(params), params.start.yaw)
    path, _ = fast_bfs(drone, params)
    if path:
      return params, path, redraws
  raise RuntimeError(f"no scene with a path in {max_redraws} draws for {what}")


def draw_scene(config: EvalConfig, index: int, drone: Drone, stage: Stage):
  """Loads test scene `index` into `stage`: (params, optimal path, redraws)."""
  rng = np.random.default_rng([config.seed, index, EVAL_STREAM])
  return solvable_scene(rng, config.room, drone, stage, config.max_redraws, f"test flight {index}")


def outcome(drone: Drone, params: scene.SceneParams, radius: float) -> str:
  """The flight's outcome from the drone's final state."""
  if drone.crashed:
    return "crashed"
  if drone.flying or drone.n_commands == 0:
    return "did_not_land"
  p = params.platform
  near = math.hypot(drone.position[0] - p.x, drone.position[1] - p.y) <= radius
  return "landed_on_platform" if near else "landed_outside"


def _pose(drone: Drone) -> list:
  return [round(float(v), 4) for v in (*drone.position, drone.yaw)]


class Evaluator(Rig):
  """Flies test flights by index with one rig (stage, drone, camera) and a policy (made by
  `make_policy`)."""

  def __init__(self, config: EvalConfig, make_policy, on_step=None):
    super().__init__(config.room, config.drone, config.camera, on_step=on_step)
    self.config = config
    self.policy = make_policy()

  def __call__(self, index: int) -> dict:
    return self.flight(index)

  def flight(self, index: int, on_start=None, on_command=None) -> dict:
    """Flies test flight `index`; returns its record (see the module docstring).

    on_start: called as on_start(drone, params) once the scene is loaded.
    on_command: called as on_command(step, action, accepted, drone) after each command.
    """
    t0 = time.perf_counter()
    params, path, redraws = draw_scene(self.config, index, self.drone, self.stage)
    if on_start is not None:
      on_start(self.drone, params)
    seconds = {"scene": time.perf_counter() - t0, "render": 0.0, "policy": 0.0, "fly": 0.0}
    drone, p = self.drone, params.platform
    start = drone.position.copy()
    trajectory, actions, refused = [_pose(drone)], [], 0
    prev = np.array([-1, -1])
    for step in range(self.config.max_commands):
      t0 = time.perf_counter()
      image = self.camera.render(drone.data)
      t1 = time.perf_counter()
      action = int(self.policy(Observation(image, drone.sensors(), prev.copy(), index, step,
                                           drone, params)))
      t2 = time.perf_counter()
      try:
        drone.execute(action)
        accepted = True
      except CommandError:
        accepted = False
        refused += 1
      seconds["render"] += t1 - t0
      seconds["policy"] += t2 - t1
      seconds["fly"] += time.perf_counter() - t2
      actions.append(action)
      prev = np.array([action, prev[0]])
      trajectory.append(_pose(drone))
      if on_command is not None:
        on_command(step, action, accepted, drone)
      if drone.crashed or (accepted and ACTIONS[action] == "land"):
        break
    end = drone.position
    return {
        "flight": index, "seed": self.config.seed, "redraws": redraws,
        "n_obstacles": len(params.obstacles), "obstacle_volume": round(params.total_obstacle_volume, 6),
        "start_distance": round(math.hypot(start[0] - p.x, start[1] - p.y), 4),
        "end_distance": round(math.hypot(end[0] - p.x, end[1] - p.y), 4),
        "flight_length": len(actions), "bfs_length": len(path), "refused": refused,
        "outcome": outcome(drone, params, self.config.platform_radius),
        "actions": actions, "trajectory": trajectory, "seconds": seconds,
    }


def run(config: EvalConfig, make_policy, workers: int = 1, progress=None) -> list[dict]:
  """Flies flights 0..config.flights-1; records in flight order, the same for any `workers`.

  Args:
    make_policy: picklable zero-argument factory of the policy (each worker makes its own).
    progress: called as progress(records so far) after each flight.
  """
  records = []
  flights = parallel.ordered(functools.partial(Evaluator, config, make_policy), 0, config.flights,
                             workers=min(workers, config.flights), name="evaluation worker")
  try:
    for record in flights:
      records.append(record)
      if progress is not None:
        progress(records)
  finally:
    flights.close()
  return records
