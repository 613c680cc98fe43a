"""Dataset collection: flights through random scenes labelled by the optimal-path search.

*sophisticated* (thesis Algorithm 2): a random scene with the drone landed at its start, the
optimal path, then for each command of it a sample (what the drone sees and senses) labelled with
that command, which is then flown, until the drone has landed on the platform.
*naive* (thesis Algorithm 1): a random flying pose in a random scene, one sample labelled with the
first command of the optimal path from there.

Flight i draws its scene from `np.random.default_rng([seed, i])`, so flights do not depend on how
many worker processes share them; scenes without a path are redrawn from the same stream.
"""

import collections
import dataclasses
import functools
import time

import numpy as np

from tello_mj import parallel, scene
from tello_mj.config import CameraConfig, DroneConfig, RoomConfig
from tello_mj.dataset import single_label_mask
from tello_mj.labeller import fast_bfs, optimal_set
from tello_mj.rig import Rig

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

  def __post_init__(self):
    if self.samples <= 0:
      raise ValueError(f"samples must be positive, got {self.samples}")
    if self.method not in METHODS:
      raise ValueError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
    if self.seed < 0:
      raise ValueError(f"seed must be >= 0, got {self.seed}")

  def to_dict(self) -> dict:
    return dataclasses.asdict(self)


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

  def __len__(self) -> int:
    return len(self.labels)

  def head(self, n: int) -> "Flight":
    return Flight({**self.record}, self.images[:n], self.sensors[:n], self.prev_commands[:n],
                  self.labels[:n], None if self.optimal is None else self.optimal[:n], self.seconds)


class Collector(Rig):
  """Makes flights by index with one rig (stage, drone, camera)."""

  def __init__(self, config: CollectConfig):
    super().__init__(config.room, config.drone, config.camera)
    self.config = config

  def __call__(self, index: int) -> "Flight":
    return self.flight(index)

  def _record(self, index: int, redraws: int, params: scene.SceneParams, path: list) -> dict:
    return {"index": index, "seed": self.config.seed, "redraws": redraws,
            **self.scene_columns(params, path)}

  def flight(self, index: int) -> Flight:
    rng = np.random.default_rng([self.config.seed, index])
    seconds = collections.Counter()
    for redraws in range(self.config.max_redraws):
      t0 = time.perf_counter()
      params = scene.sample_scene(self.config.room, rng)
      self.stage.load(params)
      if self.config.method == "naive":
        self._place_flying(params, rng)
      else:
        self.drone.reset(scene.start_position(params), params.start.yaw)
      t1 = time.perf_counter()
      path, _ = fast_bfs(self.drone, params)
      seconds["scene"] += t1 - t0
      seconds["plan"] += time.perf_counter() - t1
      if path:
        break
    else:
      raise RuntimeError(f"no scene with a path in {self.config.max_redraws} draws for flight {index}")
    record = self._record(index, redraws, params, path)
    flight = self._fly(record, params, path, seconds, 1 if self.config.method == "naive" else len(path))
    flight.seconds = dict(seconds)
    return flight

  def _fly(self, record: dict, params, path: list, seconds: collections.Counter, n: int) -> Flight:
    """Records a sample before each of the first `n` commands of `path`, then flies the command."""
    h, w = self.config.camera.height, self.config.camera.width
    images = np.empty((n, h, w), np.uint8)
    sensors = np.empty((n, 3), np.float32)
    prev = np.full((n, 2), -1, np.int8)
    optimal = single_label_mask(path[:n])
    last = (-1, -1) if self.drone.n_commands == 0 else (0, -1)  # naive poses count a takeoff
    for i, action in enumerate(path[:n]):
      t0 = time.perf_counter()
      images[i] = self.camera.render(self.drone.data)
      t1 = time.perf_counter()
      seconds["render"] += t1 - t0
      if self.config.optimal_sets:
        optimal[i] = optimal_set(self.drone, params, path[i:])
        seconds["plan"] += time.perf_counter() - t1
        t1 = time.perf_counter()
      sensors[i] = self.drone.sensors()
      prev[i] = last
      last = (action, last[0])
      if i + 1 < n and not self.drone.execute(action):
        # A ray that grazes an obstacle can differ between the planner's exact headings and the
        # flown ones; the samples so far stay, correctly labelled, and the flight ends here.
        n = i + 1
        break
      seconds["fly"] += time.perf_counter() - t1
    return Flight(record, images[:n], sensors[:n], prev[:n], np.asarray(path[:n], np.int8), optimal[:n])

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


def _flights_in_order(config: CollectConfig, start: int, workers: int):
  """Yields flights start, start+1, ... made by `workers` processes (in this one when 1)."""
  return parallel.ordered(functools.partial(Collector, config), start, workers=workers,
                          name="collection worker")


def run(config: CollectConfig, path, workers: int = 1, progress=None) -> dict:
  """Collects `config.samples` samples into `path`, resuming a partly written file.

  Args:
    config: what to collect.
    path: the .h5 file; an existing one must come from the same config.
    workers: processes that make flights (the file is the same for any count).
    progress: called as progress(n_samples, n_flights) after each flight written.
  Returns:
    {"samples", "flights", "resumed_from", "seconds": time per stage summed over the flights
    written in this run ("scene", "plan", "render", "fly" in the workers, "write" here)}.
  """
  from tello_mj.dataset import DatasetWriter
  if workers < 1:
    raise ValueError(f"workers must be >= 1, got {workers}")
  shape = (config.camera.height, config.camera.width)
  with DatasetWriter(path, config.to_dict(), shape) as writer:
    resumed_from = writer.n_samples
    seconds = collections.Counter()
    if writer.n_samples < config.samples:
      flights = _flights_in_order(config, writer.n_flights, workers)
      try:
        for flight in flights:
          remaining = config.samples - writer.n_samples
          if len(flight) > remaining:
            flight = flight.head(remaining)
          t0 = time.perf_counter()
          writer.append_flight(flight.record, flight.images, flight.sensors, flight.prev_commands,
                               flight.labels, flight.optimal)
          seconds["write"] += time.perf_counter() - t0
          seconds.update(flight.seconds)
          if progress is not None:
            progress(writer.n_samples, writer.n_flights)
          if writer.n_samples >= config.samples:
            break
      finally:
        flights.close()
    return {"samples": writer.n_samples, "flights": writer.n_flights, "resumed_from": resumed_from,
            "seconds": dict(seconds)}
