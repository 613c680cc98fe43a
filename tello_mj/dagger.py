"""DAgger with the optimal-path search as the expert: `tello-mj dagger`.

Round 0 collects oracle flights (as `collect`) and trains. Each later round i flies the current
model in fresh rooms, with the oracle acting instead at each command with probability
beta_i = beta ** i, labels every visited state with the oracle's command and optimal set, appends
the samples, and retrains from the previous round's weights. After every round the model flies the
same test flights (closed-loop evaluation) and a line goes to dagger.json.

Files in --out: data.h5 (every round's samples), round_K/ (that round's training run), dagger.json
(config and one entry per finished round), dagger_timing.json, dagger.png. A run stopped at any
point resumes at its last finished round: the unfinished round's samples are cut off and made
again from the same seeds, so the result equals an uninterrupted run.
"""

import dataclasses
import functools
import json
import pathlib
import shutil
import time

import numpy as np

from tello_mj import evaluate, parallel, report
from tello_mj.collect import Collector, CollectConfig, Flight
from tello_mj.config import CameraConfig, DroneConfig, RoomConfig
from tello_mj.dataset import DatasetWriter
from tello_mj.drone import ACTIONS, CommandError
from tello_mj.labeller import fast_bfs, optimal_set
from tello_mj.rig import Rig

DAGGER_STREAM = 0xDA66  # fourth seed word of DAgger rooms (collection rooms have two, test rooms three)
ROUND_STRIDE = 10_000_000  # flight index of round r, flight k: r * ROUND_STRIDE + k (int32 in the file)


@dataclasses.dataclass(frozen=True)
class DaggerConfig:
  rounds: int
  samples_per_round: int
  first_round_samples: int | None = None  # round 0's oracle samples (default samples_per_round)
  seed: int = 0
  beta: float = 0.5  # the oracle acts with probability beta ** round
  target: str = "set"  # training target (train.TrainConfig.target)
  epochs: int = 10  # per round (early stopping with `patience` inside it)
  patience: int = 10
  eval_flights: int = 200
  eval_seed: int = 0
  max_commands: int = 100
  camera: CameraConfig = CameraConfig()
  room: RoomConfig = RoomConfig()
  drone: DroneConfig = DroneConfig()

  def __post_init__(self):
    for name in ("rounds", "samples_per_round", "epochs", "patience", "eval_flights", "max_commands"):
      if getattr(self, name) <= 0:
        raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
    if not 0.0 <= self.beta <= 1.0:
      raise ValueError(f"beta must be in [0, 1], got {self.beta}")
    if self.first_round_samples is not None and self.first_round_samples <= 0:
      raise ValueError(f"first_round_samples must be positive, got {self.first_round_samples}")

  def round_samples(self, round_index: int) -> int:
    if round_index == 0 and self.first_round_samples is not None:
      return self.first_round_samples
    return self.samples_per_round

  def identity(self) -> dict:
    """What a resumed run must share with the stopped one: everything but the round budget."""
    return {k: v for k, v in dataclasses.asdict(self).items() if k != "rounds"}


class DaggerFlyer(Rig):
  """Makes round `r` flights by index: the model flies, the oracle sometimes acts, every visited
  state gets the oracle's label and optimal set. Flight k of round r draws its room from
  rng([seed, r, k, DAGGER_STREAM])."""

  def __init__(self, config: DaggerConfig, round_index: int, model_dir):
    super().__init__(config.room, config.drone, config.camera)
    self.config, self.round = config, round_index
    self.beta = config.beta ** round_index
    self.policy = evaluate.ModelPolicy(model_dir, camera=config.camera.preset)

  def __call__(self, k: int) -> Flight:
    return self.flight(k)

  def flight(self, k: int) -> Flight:
    c, drone = self.config, self.drone
    rng = np.random.default_rng([c.seed, self.round, k, DAGGER_STREAM])
    params, path, redraws = evaluate.solvable_scene(rng, c.room, drone, self.stage, 1000,
                                                    f"DAgger flight {k}")
    record = {"index": self.round * ROUND_STRIDE + k, "seed": c.seed, "redraws": redraws,
              **self.scene_columns(params, path)}
    images, sensors, prevs, labels, masks, poses = [], [], [], [], [], []
    prev = np.array([-1, -1])
    for step in range(c.max_commands):
      if step:  # the start's path is known
        path, _ = fast_bfs(drone, params)
      if not path:  # the model flew somewhere the platform cannot be reached from
        break
      image = self.camera.render(drone.data)
      images.append(image)
      sensors.append(drone.sensors())
      prevs.append(prev.copy())
      labels.append(path[0])
      masks.append(optimal_set(drone, params, path))
      poses.append((*drone.position, drone.yaw, drone.flying))
      if rng.random() < self.beta:
        action = path[0]
      else:
        action = int(self.policy(evaluate.Observation(image, sensors[-1], prev.copy(), k, step, drone, params)))
      try:
        drone.execute(action)
        accepted = True
      except CommandError:
        accepted = False
      prev = np.array([action, prev[0]])
      if drone.crashed or (accepted and ACTIONS[action] == "land"):
        break
    shape = (c.camera.height, c.camera.width)
    flight = Flight(record, np.array(images, np.uint8).reshape(-1, *shape),
                    np.array(sensors, np.float32).reshape(-1, 3),
                    np.array(prevs, np.int8).reshape(-1, 2), np.array(labels, np.int8),
                    np.array(masks, np.uint8))
    flight.poses = np.array(poses, float).reshape(-1, 5)  # x, y, z, yaw, flying (not stored)
    return flight


def _round_flights(config: DaggerConfig, round_index: int, out: pathlib.Path, workers: int):
  if round_index == 0:
    collect_config = CollectConfig(samples=config.round_samples(0), seed=config.seed,
                                   camera=config.camera, room=config.room, drone=config.drone)
    make = functools.partial(Collector, collect_config)
  else:
    make = functools.partial(DaggerFlyer, config, round_index, out / f"round_{round_index - 1}")
  return parallel.ordered(make, 0, workers=workers, name="DAgger worker")


def _write_round(config, round_index, out, writer, workers, progress) -> int:
  """Appends the round's flights until it holds its new samples; returns their flight count."""
  target = writer.n_samples + config.round_samples(round_index)
  if progress is not None:
    progress(round_index, writer.n_samples)  # the round starts
  flights = _round_flights(config, round_index, out, workers)
  n = 0
  try:
    for flight in flights:
      if len(flight) == 0:
        continue
      if len(flight) > target - writer.n_samples:
        flight = flight.head(target - writer.n_samples)
      writer.append_flight(flight.record, flight.images, flight.sensors, flight.prev_commands,
                           flight.labels, flight.optimal)
      n += 1
      if progress is not None:
        progress(round_index, writer.n_samples)
      if writer.n_samples >= target:
        break
  finally:
    flights.close()
  return n


def run(config: DaggerConfig, out, workers: int = 1, progress=None, log=print) -> dict:
  """Runs (or resumes) the rounds; returns the dagger.json contents.

  progress: called as progress(round, samples in the file) when a round starts and after each flight.
  """
  from train_jax import checkpoint, train
  out = pathlib.Path(out)
  out.mkdir(parents=True, exist_ok=True)
  state_path, timing_path = out / "dagger.json", out / "dagger_timing.json"
  state = {"config": config.identity(), "rounds": []}
  timing = []
  if state_path.exists():
    state = json.loads(state_path.read_text())
    if state["config"] != json.loads(json.dumps(config.identity())):
      raise ValueError(f"{out} holds a DAgger run with other settings; use the same options "
                       "(--rounds may grow), or another --out")
    timing = json.loads(timing_path.read_text()) if timing_path.exists() else []
  done = state["rounds"]
  file_config = {"camera": dataclasses.asdict(config.camera), "dagger": config.identity()}
  shape = (config.camera.height, config.camera.width)
  with DatasetWriter(out / "data.h5", file_config, shape) as writer:
    writer.truncate(done[-1]["flights"] if done else 0)  # cut an unfinished round's samples
  for r in range(len(done), config.rounds):
    t0 = time.perf_counter()
    run_dir = out / f"round_{r}"
    shutil.rmtree(run_dir, ignore_errors=True)  # an unfinished round starts over
    with DatasetWriter(out / "data.h5", file_config, shape) as writer:
      new_flights = _write_round(config, r, out, writer, workers, progress)
      samples, flights = writer.n_samples, writer.n_flights
    t1 = time.perf_counter()
    init = None if r == 0 else checkpoint.load_model(out / f"round_{r - 1}")[0]
    train_config = train.TrainConfig(epochs=config.epochs, patience=config.patience, seed=config.seed,
                                     target=config.target)
    result = train.fit(train_config, out / "data.h5", run_dir, init=init)
    t2 = time.perf_counter()
    eval_config = evaluate.EvalConfig(flights=config.eval_flights, seed=config.eval_seed,
                                      camera=config.camera, room=config.room, drone=config.drone,
                                      max_commands=config.max_commands)
    records = evaluate.run(eval_config, functools.partial(evaluate.ModelPolicy, run_dir,
                                                          config.camera.preset), workers=workers)
    summary = report.summarize(records, {})
    t3 = time.perf_counter()
    test = result["test"]
    done.append({"round": r, "beta": config.beta ** r if r else 1.0, "samples": samples,
                 "flights": flights, "new_flights": new_flights, "epochs": result["epochs"],
                 "test_accuracy": test["accuracy"], "test_macro_f1": test["macro_f1"],
                 "test_set_accuracy": test["set_accuracy"], "outcomes": summary["outcomes"],
                 "landed_no_obstacles": summary["by_obstacles"][0]["landed_on_platform"]})
    timing.append({"round": r, "data_s": t1 - t0, "train_s": t2 - t1, "eval_s": t3 - t2})
    state_path.write_text(json.dumps(state, indent=2) + "\n")
    timing_path.write_text(json.dumps(timing, indent=2) + "\n")
    _plot(done, out / "dagger.png")
    o = summary["outcomes"]
    log(f"round {r}: {samples:,} samples; landed {100 * o['landed_on_platform']:.1f}%, crashed "
        f"{100 * o['crashed']:.1f}% of {config.eval_flights} test flights; set accuracy "
        f"{100 * test['set_accuracy']:.1f}%")
  return state


def _plot(rounds: list[dict], path: pathlib.Path) -> None:
  import cv2
  from tello_mj import plots
  series = [("landed on platform %", [(r["samples"], 100 * r["outcomes"]["landed_on_platform"]) for r in rounds],
             report.COLOURS["landed_on_platform"]),
            ("crashed %", [(r["samples"], 100 * r["outcomes"]["crashed"]) for r in rounds],
             report.COLOURS["crashed"])]
  cv2.imwrite(str(path), plots.scatter(series, "DAgger: test flights by labelled samples",
                                       "labelled samples", "% of test flights", connect=True,
                                       y_max=100.0))
