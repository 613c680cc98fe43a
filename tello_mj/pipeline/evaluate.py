"""Closed-loop test flights: a policy flies the drone from its landed start in random rooms.

Flight k flies room k of the evaluation seed's test stream (`flight.evaluation_rng`), redrawn from
the same stream until the optimal-path search finds a path; `split="validation"` flies the
validation stream instead, for choosing a model without looking at the test flights. The same seed
gives the same rooms to every policy, so policies compare flight by flight. A flight is one
`flight.fly`: it ends when the drone has landed, crashed, or sent `max_commands` commands; a
command the SDK refuses (forward before takeoff) is a no-op that still counts.
"""

import dataclasses
import functools
import math
import time
from collections.abc import Iterator

from tello_mj.pipeline import flight, lockstep, parallel
from tello_mj.pipeline.flight import OUTCOMES, OraclePolicy, RandomPolicy  # noqa: F401 (public here)
from tello_mj.sim import scene
from tello_mj.sim.appearance import check_mode, check_parts
from tello_mj.sim.config import CameraConfig, DroneConfig, RoomConfig
from tello_mj.sim.rig import Rig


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
  max_redraws: int = flight.MAX_REDRAWS
  split: str = "test"  # which room stream: "test" (reported) or "validation" (model choice)
  scenes: tuple = ()  # scene.json files to fly instead, one flight each (flights = their count)
  appearance: str = "default"  # the random rooms' looks (tello_mj.sim.appearance.MODES)
  without: tuple = ()  # parts taken from each look (tello_mj.sim.appearance.without)

  def __post_init__(self):
    if self.flights <= 0:
      raise ValueError(f"flights must be positive, got {self.flights}")
    if self.seed < 0:
      raise ValueError(f"seed must be >= 0, got {self.seed}")
    if self.max_commands <= 0:
      raise ValueError(f"max_commands must be positive, got {self.max_commands}")
    if self.split not in flight.ROOM_STREAMS:
      raise ValueError(f"split must be one of {', '.join(flight.ROOM_STREAMS)}, got {self.split!r}")
    check_mode(self.appearance)
    check_parts(self.without)
    object.__setattr__(self, "without", tuple(self.without))
    if self.scenes and self.flights != len(self.scenes):
      raise ValueError(f"flights must be the number of scenes ({len(self.scenes)}), got {self.flights}")

  def to_dict(self) -> dict:
    """The config as reports store it; `appearance` only when not the default (as before it)."""
    d = dataclasses.asdict(self)
    if d["appearance"] == "default":
      del d["appearance"]
    if not d["without"]:
      del d["without"]
    return d


AHEAD = 64  # records a worker may hold for the consumer (small; with 2, one waiting on another's long flight idled)


def _pose(pose) -> list:
  return [round(float(v), 4) for v in pose[:4]]


class Evaluator(Rig):
  """Flies evaluation flights by index with one rig (stage, drone, camera) and a policy value;
  `imap` flies a stream of them `batch_flights` at a time (tello_mj.pipeline.lockstep), on as
  many rigs, where the policy batches."""

  def __init__(self, config: EvalConfig, policy, on_step=None, batch_flights: int = 1):
    super().__init__(config.room, config.drone, config.camera, on_step=on_step)
    if batch_flights < 1:
      raise ValueError(f"batch_flights must be >= 1, got {batch_flights}")
    self.config = config
    self.policy = policy
    self.batch_flights = batch_flights

  def __call__(self, index: int) -> dict:
    return self.flight(index)

  def imap(self, indices) -> Iterator[dict]:
    """The records of flights `indices`, in their order (the same as `flight` gives one by one)."""
    n = self.batch_flights if lockstep.batches(self.policy) else 1
    rigs = self.sharing(n)
    return lockstep.run(lambda index, seconds, slot: self.steps(index, seconds, rigs[slot]), indices, self.policy, n)

  def draw_scene(self, index: int, rig: Rig | None = None):
    """Loads evaluation room `index` into the rig (this one when None), the drone landed at its
    start: (params, optimal path, redraws). A room from `config.scenes` is never redrawn: where
    the fast search finds no path the exact one decides, and the path is None when no path exists."""
    rig = self if rig is None else rig
    if self.config.scenes:
      params = scene.load_scene(self.config.scenes[index], without=self.config.without)
      rig.load(params)
      return params, flight.shortest_path(rig.drone, params), 0
    rng = flight.evaluation_rng(self.config.seed, index, self.config.split)
    return flight.solvable_scene(rng, rig, f"{self.config.split} flight {index}", self.config.max_redraws,
                                 appearance=self.config.appearance, without=self.config.without)

  def flight(self, index: int, on_start=None, on_command=None) -> dict:
    """Flies evaluation flight `index` with this rig; returns its record.

    on_start: called as on_start(drone, params) once the room is loaded.
    on_command: called as on_command(step, action, accepted, drone) after each command.
    """
    return flight.fly_alone(lambda seconds: self.steps(index, seconds, self, on_start, on_command), self.policy)

  def steps(self, index: int, seconds: dict, rig: Rig, on_start=None, on_command=None):
    """Flight `index` on `rig` as a generator of observations (flight.steps) that returns its
    record; the policy's time goes into `seconds["policy"]` (flight.drive and lockstep.run add it)."""
    t0 = time.perf_counter()
    params, path, redraws = self.draw_scene(index, rig)
    if on_start is not None:
      on_start(rig.drone, params)
    seconds["scene"] = time.perf_counter() - t0
    start = rig.drone.position.copy()
    p = params.platform
    if path is None:  # a given room the platform cannot be reached in: nothing to fly
      return {**self._room_columns(index, redraws, params, start), "end_distance": None,
              "flight_length": 0, "bfs_length": None, "refused": 0, "outcome": "unreachable",
              "actions": [], "trajectory": [_pose((*start, rig.drone.yaw))],
              "seconds": {"scene": seconds["scene"], "render": 0.0, "policy": 0.0, "fly": 0.0},
              **self._scene_file(index)}
    log = yield from flight.steps(rig, params, self.config.max_commands, flight=index,
                                  observers=() if on_command is None else (on_command,), keep_images=False,
                                  seconds=seconds)
    end = rig.drone.position
    return {
        **self._room_columns(index, redraws, params, start),
        "end_distance": round(math.hypot(end[0] - p.x, end[1] - p.y), 4),
        "flight_length": len(log), "bfs_length": len(path), "refused": int((~log.accepted).sum()),
        "outcome": flight.outcome(rig.drone, params, self.config.platform_radius),
        "actions": [int(a) for a in log.actions], "trajectory": [_pose(q) for q in log.poses],
        "seconds": {"scene": seconds["scene"], "render": seconds["render"], "policy": seconds["policy"],
                    "fly": seconds["fly"]}, **self._scene_file(index),
    }

  def _room_columns(self, index: int, redraws: int, params, start) -> dict:
    p = params.platform
    look = ({} if self.config.appearance == "default" else {"appearance": self.config.appearance}) | (
        {"without": list(self.config.without)} if self.config.without else {})
    return {"flight": index, "seed": self.config.seed, "redraws": redraws, **look,
            "n_obstacles": len(params.obstacles), "obstacle_volume": round(params.total_obstacle_volume, 6),
            "start_distance": round(math.hypot(start[0] - p.x, start[1] - p.y), 4)}

  def _scene_file(self, index: int) -> dict:
    return {"scene_file": str(self.config.scenes[index])} if self.config.scenes else {}


def run(config: EvalConfig, policy, workers: int = 1, progress=None,
        executor: parallel.Executor = parallel.LOCAL, batch_flights: int = 1) -> list[dict]:
  """Flies flights 0..config.flights-1; records in flight order, the same for any `workers` and
  any `batch_flights`.

  Args:
    policy: a picklable policy value (flight.Policy); each worker flies its own copy.
    batch_flights: flights each worker flies in lockstep where the policy batches (lockstep.run).
    progress: called as progress(records so far) after each flight.
    executor: local processes or Ray actors (the same records either way).
  """
  records = []
  flights = parallel.ordered(functools.partial(Evaluator, config, policy, batch_flights=batch_flights),
                             0, config.flights,
                             workers=min(workers, config.flights), name="evaluation worker",
                             executor=executor, ahead=AHEAD)
  try:
    for record in flights:
      records.append(record)
      if progress is not None:
        progress(records)
  finally:
    flights.close()
  return records
