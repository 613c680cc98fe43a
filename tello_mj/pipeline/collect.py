"""Dataset collection: flights through random scenes labelled by the optimal-path search.

*sophisticated* (thesis Algorithm 2): a random scene with the drone landed at its start, the
optimal path, then for each command of it a sample (what the drone sees and senses) labelled with
that command, which is then flown, until the drone has landed on the platform.
*naive* (thesis Algorithm 1): a random flying pose in a random scene, one sample labelled with the
first command of the optimal path from there.

Flight i draws its scene from `flight.collection_rng(seed, i)`, so flights do not depend on how
many worker processes share them; scenes without a path are redrawn from the same stream. A
flight is one `flight.fly` of the oracle's path as a policy.
"""

import collections
import dataclasses
import functools
import time

import numpy as np

from tello_mj.oracle.labeller import optimal_set
from tello_mj.oracle.planner import GOAL_RADIUS
from tello_mj.pipeline import flight, parallel
from tello_mj.pipeline.dataset import single_label_mask
from tello_mj.sim import scene
from tello_mj.sim.appearance import check_mode
from tello_mj.sim.config import CameraConfig, DroneConfig, RoomConfig
from tello_mj.sim.rig import Rig

METHODS = ("sophisticated", "naive")


@dataclasses.dataclass(frozen=True)
class CollectConfig:
  """Everything that determines a dataset (stored in its attrs)."""

  samples: int
  method: str = "sophisticated"
  seed: int = 0
  camera: CameraConfig = CameraConfig()
  room: RoomConfig = RoomConfig()
  drone: DroneConfig = DroneConfig()
  max_redraws: int = 1000  # scenes drawn per flight before giving up
  optimal_sets: bool = True  # label every optimal first command too (dataset `optimal` masks)
  goal_radius: float = GOAL_RADIUS  # the oracle lands within this of the platform centre (m)
  appearance: str = "default"  # the rooms' looks (tello_mj.sim.appearance.MODES)

  def __post_init__(self):
    if self.samples <= 0:
      raise ValueError(f"samples must be positive, got {self.samples}")
    if self.method not in METHODS:
      raise ValueError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
    if self.seed < 0:
      raise ValueError(f"seed must be >= 0, got {self.seed}")
    check_mode(self.appearance)
    if not 0 < self.goal_radius <= self.room.platform_size / 2:
      raise ValueError(f"goal radius must be in (0, {self.room.platform_size / 2}] m (the platform's "
                       f"half-width), got {self.goal_radius}")

  def to_dict(self) -> dict:
    """The file's config; `appearance` only when not the default (as files written before it)."""
    d = dataclasses.asdict(self)
    if d["appearance"] == "default":
      del d["appearance"]
    return d


@dataclasses.dataclass
class Flight:
  """One flight's samples and its row of the flights table."""

  record: dict
  images: np.ndarray  # (n, H, W) uint8
  sensors: np.ndarray  # (n, 3) float32
  prev_commands: np.ndarray  # (n, 2) int8
  labels: np.ndarray  # (n,) int8
  optimal: np.ndarray | None = None  # (n,) uint8 masks of all optimal commands
  seconds: dict = dataclasses.field(default_factory=dict)  # time per stage spent making it
  poses: np.ndarray | None = None  # (n, 5) x, y, z, yaw, flying of each sample (not stored)
  twin: "Flight | None" = None  # the same states in the grey room's look, written after it (dagger twins)

  def __len__(self) -> int:
    return len(self.labels)

  @property
  def size(self) -> int:
    """Its samples in a file: its own, and as many again for a twin."""
    return len(self) * (1 if self.twin is None else 2)

  def head(self, n: int) -> "Flight":
    """Its first `n` states (and its twin's)."""
    cut = lambda a: None if a is None else a[:n]  # noqa: E731
    return Flight({**self.record}, self.images[:n], self.sensors[:n], self.prev_commands[:n],
                  self.labels[:n], cut(self.optimal), self.seconds, cut(self.poses),
                  None if self.twin is None else self.twin.head(n))


class _OraclePath(flight.PathPolicy):
  """The oracle's path as a policy that also labels every state with its optimal set."""

  def __init__(self, path, optimal_sets: bool, radius: float):
    super().__init__(path)
    self.optimal_sets, self.radius = optimal_sets, radius
    self.masks = []

  def __call__(self, obs: flight.Observation) -> int | None:
    if self.optimal_sets and obs.step < len(self.path):
      self.masks.append(optimal_set(obs.drone, obs.scene, self.path[obs.step:], self.radius))
    return super().__call__(obs)


class Collector(Rig):
  """Makes flights by index with one rig (stage, drone, camera)."""

  def __init__(self, config: CollectConfig):
    super().__init__(config.room, config.drone, config.camera)
    self.config = config

  def __call__(self, index: int) -> "Flight":
    return self.flight(index)

  def flight(self, index: int) -> Flight:
    """Flight `index`: a sample before each of the optimal path's commands (the first only, for
    naive), the command then flown. A ray that grazes an obstacle can differ between the
    planner's exact headings and the flown ones: a crash ends the flight after its sample."""
    rng = flight.collection_rng(self.config.seed, index)
    naive = self.config.method == "naive"
    t0 = time.perf_counter()
    params, path, redraws = flight.solvable_scene(
        rng, self, f"flight {index}", self.config.max_redraws,
        place=(lambda params: self._place_flying(params, rng)) if naive else None,
        radius=self.config.goal_radius, appearance=self.config.appearance)
    scene_s = time.perf_counter() - t0  # drawing rooms and searching their paths
    record = {"index": index, "seed": self.config.seed, "redraws": redraws,
              **self.scene_columns(params, path)}
    n = 1 if naive else len(path)
    # The whole path: the optimal sets look ahead on it.
    policy = _OraclePath(path, self.config.optimal_sets, self.config.goal_radius)
    log = flight.fly(self, params, policy, n, flight=index)
    n = len(log)
    optimal = (np.array(policy.masks[:n], np.uint8) if self.config.optimal_sets
               else single_label_mask(log.actions))
    seconds = {"scene": scene_s, "plan": log.seconds["policy"],
               "render": log.seconds["render"], "fly": log.seconds["fly"]}
    return Flight(record, log.images, log.sensors, log.prev_commands, log.actions, optimal, seconds,
                  log.poses[:n])

  def _place_flying(self, params: scene.SceneParams, rng: np.random.Generator) -> None:
    """A uniformly random collision-free flying pose; the takeoff point is the surface below."""
    room = params.room
    for _ in range(room.max_tries):
      x, y = rng.uniform(0.1, room.size[0] - 0.1), rng.uniform(0.1, room.size[1] - 0.1)
      z = rng.uniform(scene.TELLO_HALF[2] + 0.05, room.size[2] - 0.1)
      yaw = float(rng.uniform(0, 2 * np.pi))
      if scene.is_free(params, (x, y, z)):
        break
    else:
      raise RuntimeError("could not place the drone in free space")
    self.drone.hover_at((x, y, z), yaw)


# ----------------------------------------------------------------------------------------------
# Running a collection: worker processes, an ordered merge, and a durable file.


def _flights_in_order(config: CollectConfig, start: int, workers: int, executor: parallel.Executor):
  """Yields flights start, start+1, ... made by `workers` processes (in this one when 1)."""
  return parallel.ordered(functools.partial(Collector, config), start, workers=workers, executor=executor,
                          name="collection worker")


def run(config: CollectConfig, path, workers: int = 1, progress=None,
        executor: parallel.Executor = parallel.LOCAL, compression: tuple | None = None) -> dict:
  """Collects `config.samples` samples into `path`, resuming a partly written file.

  Args:
    config: what to collect.
    path: the .h5 file; an existing one must come from the same config.
    workers: processes that make flights (the file is the same for any count).
    executor: local processes or Ray actors (the file is the same for either).
    progress: called as progress(n_samples, n_flights) after each flight written.
    compression: the images' filter in a new file (default `dataset.IMAGE_COMPRESSION`).
  Returns:
    {"samples", "flights", "resumed_from", "seconds": time per stage summed over the flights
    written in this run ("scene", "plan", "render", "fly" in the workers, "write" here)}.
  """
  from tello_mj.pipeline.dataset import IMAGE_COMPRESSION, DatasetWriter
  if workers < 1:
    raise ValueError(f"workers must be >= 1, got {workers}")
  shape = (config.camera.height, config.camera.width)
  with DatasetWriter(path, config.to_dict(), shape, compression=compression or IMAGE_COMPRESSION,
                     target="samples") as writer:
    if 0 < writer.n_samples < config.samples:
      # The last flight may have been cut to an earlier, smaller --samples (or be the one a kill
      # interrupted): it is made again, so a resumed or grown file equals one made in one go.
      writer.truncate(writer.n_flights - 1)
    resumed_from = writer.n_samples
    seconds = collections.Counter()
    if writer.n_samples < config.samples:
      flights = _flights_in_order(config, writer.n_flights, workers, executor)
      try:
        for made in flights:
          remaining = config.samples - writer.n_samples
          if len(made) > remaining:
            made = made.head(remaining)
          t0 = time.perf_counter()
          writer.append(made)
          seconds["write"] += time.perf_counter() - t0
          seconds.update(made.seconds)
          if progress is not None:
            progress(writer.n_samples, writer.n_flights)
          if writer.n_samples >= config.samples:
            break
      finally:
        flights.close()
    return {"samples": writer.n_samples, "flights": writer.n_flights, "resumed_from": resumed_from,
            "seconds": dict(seconds)}
