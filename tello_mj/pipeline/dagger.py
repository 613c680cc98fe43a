"""DAgger with the optimal-path search as the expert: `tello-mj dagger`.

Round 0 collects oracle flights (as `collect`) and trains. Each later round i flies the current
model in fresh rooms, with the oracle acting instead at each command with probability
beta_i = beta ** i, labels every visited state with the oracle's command and optimal set, appends
the samples, and retrains from the previous round's weights. After every round the model flies the
same test flights (closed-loop evaluation) and a line goes to dagger.json. With `oracle` "searching"
the expert is tello_mj.pipeline.searching (it knows only what the flight's camera has shown): round
0 flies it instead of collecting optimal paths, and it labels every later state. With `oracle`
"teacher" the expert is a trained pilot, `teacher` (tello_mj.pipeline.teacher: it sees each state as
the grey room would show it): round 0 flies it, and it labels every later state with its own
command; with `twins` as well, each flight is written twice, the second time with the teacher's
grey-twin frames (the same states, sensors and labels), so that the learner keeps acting in the grey
room as the teacher does. With `init` (a trained model's directory) round 0 trains from that model's
weights instead of fresh ones: DAgger that fine-tunes a model, e.g. the shipped one on other looks;
with `init_flies` as well, round 0 flies that model (oracle share beta) rather than collecting
oracle flights, as if it were round 0's predecessor (round i: beta ** (i + 1)): DAgger continued
from it. `lr`: Adam's step size (smaller keeps more of a model to start from); `l2`: the weight
decay's weight (train.TrainConfig.l2).

Files in --out: data.h5 (every round's samples), round_K/ (that round's training run), dagger.json
(config and one entry per finished round), dagger_timing.json, dagger.png. A run stopped at any
point resumes at its last finished round: the unfinished round's samples are cut off and made
again from the same seeds, so the result equals an uninterrupted run; a round stopped in its
training keeps its samples (round_K/collected.json says they are all in the file) and its training
goes on from its last epoch's checkpoint.
"""

import dataclasses
import functools
import hashlib
import json
import pathlib
import shutil
import time
from collections.abc import Callable

from tello_mj.choices import ORACLES, SEARCHING_PRESETS
from tello_mj.pipeline import configs, evaluate, files, parallel, report
from tello_mj.pipeline.collect import CollectConfig, Collector
from tello_mj.pipeline.dagger_flights import DaggerFlyer
from tello_mj.pipeline.dataset import ROUND_STRIDE, TWIN_OFFSET, DatasetWriter  # noqa: F401 (how a round numbers its flights)
from tello_mj.sim.appearance import check_mode
from tello_mj.sim.config import CameraConfig, DroneConfig, RoomConfig
from train_jax.config import TrainConfig

RESUME = "free space and rerun the same command to resume at the last finished round"


TRAIN = TrainConfig(epochs=10, target="set")  # a round's training where the config does not say


def training(**fields) -> TrainConfig:
  """A DAgger round's TrainConfig: TRAIN with `fields` replaced."""
  return dataclasses.replace(TRAIN, **fields)


@dataclasses.dataclass(frozen=True)
class DaggerConfig:
  rounds: int
  samples_per_round: int
  first_round_samples: int | None = None  # round 0's oracle samples (default samples_per_round)
  seed: int = 0  # the rooms' seed (the command line's --seed sets train.seed too)
  beta: float = 0.5  # the oracle acts with probability beta ** round
  train: TrainConfig = TRAIN  # every round's training, as `tello-mj train`'s
  appearance: str = "default"  # the rooms' looks (tello_mj.sim.appearance.MODES)
  oracle: str = "optimal"  # the expert: "optimal" (knows the platform), "searching" or "teacher" (ORACLES)
  teacher: str | None = None  # oracle "teacher": the trained model's directory that labels
  twins: bool = False  # oracle "teacher": write each flight again with the teacher's grey-twin frames
  init: str | None = None  # a trained model's directory: round 0 trains from its weights (same network)
  init_flies: bool = False  # with init: round 0 flies that model as a later round would (DAgger continued)
  eval_flights: int = 200
  eval_seed: int = 0
  max_commands: int = 100
  camera: CameraConfig = CameraConfig()
  room: RoomConfig = RoomConfig()
  drone: DroneConfig = DroneConfig()

  def __post_init__(self):
    for name in ("rounds", "samples_per_round", "eval_flights", "max_commands"):
      if getattr(self, name) <= 0:
        raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
    if not 0.0 <= self.beta <= 1.0:
      raise ValueError(f"beta must be in [0, 1], got {self.beta}")
    if self.first_round_samples is not None and self.first_round_samples <= 0:
      raise ValueError(f"first_round_samples must be positive, got {self.first_round_samples}")
    if self.oracle not in ORACLES:
      raise ValueError(f"oracle must be one of {', '.join(ORACLES)}, got {self.oracle!r}")
    check_mode(self.appearance)
    if (self.oracle == "teacher") != (self.teacher is not None):
      raise ValueError("oracle 'teacher' needs teacher (a trained model's directory), and teacher needs it")
    if self.twins and self.teacher is None:
      raise ValueError("twins needs oracle 'teacher' (its grey-twin frames)")
    if (self.train.consistency or self.train.augment_blur_on == "looks") and not self.twins:
      raise ValueError("train.consistency and train.augment_blur_on 'looks' act on grey twins: they need twins")
    if self.oracle == "searching" and self.camera.preset not in SEARCHING_PRESETS:
      raise ValueError(f"oracle 'searching' sees with a single pinhole view: camera preset "
                       f"{' or '.join(SEARCHING_PRESETS)}, not {self.camera.preset}")
    if self.init_flies and self.init is None:
      raise ValueError("init_flies needs init (the model that flies round 0)")

  def model_flies(self, round_index: int) -> bool:
    """Whether a model flies round `round_index` (every round after 0; round 0 where init_flies)."""
    return round_index > 0 or self.init_flies

  def oracle_share(self, round_index: int) -> float:
    """How often the oracle acts in round `round_index`'s flights: beta ** round (round 0: 1, its
    flights the oracle's alone), or beta ** (round + 1) where the init model flies round 0."""
    return self.beta ** (round_index + 1 if self.init_flies else round_index)

  def round_samples(self, round_index: int) -> int:
    if round_index == 0 and self.first_round_samples is not None:
      return self.first_round_samples
    return self.samples_per_round

  def identity(self) -> dict:
    """What a resumed run must share with the stopped one: everything but the round budget and
    where its models lie (their weights instead) and the training's memory cache."""
    identity = configs.fields_of(self)
    del identity["rounds"]
    identity["train"] = json.loads(json.dumps(self.train.settings()))  # (as the file holds it)
    for name in ("init", "teacher"):
      if getattr(self, name) is not None:  # its weights, wherever the directory lies
        identity[name] = weights_hash(getattr(self, name))
    return identity


def weights_hash(model_dir) -> str:
  """sha256 of a trained model's weights file (model.npz); ValueError naming the directory when it
  holds none."""
  path = pathlib.Path(model_dir) / "model.npz"
  try:
    return hashlib.sha256(path.read_bytes()).hexdigest()
  except OSError:
    raise ValueError(f"init {model_dir}: no trained model there (no model.npz); give a directory that "
                     "'tello-mj train' or 'tello-mj dagger' wrote a model into") from None


@dataclasses.dataclass(frozen=True)
class Learner:
  """How DAgger trains and loads its models; the command line passes train_jax's
  (`train_jax.train.dagger_learner()`), so this package never imports a learning library.

  fit(data_path, run_dir, previous_run_dir or None, DaggerConfig) trains a round's model into
  run_dir (from the previous round's weights, round 0 from config.init's or fresh ones; from
  run_dir's own checkpoint where a stopped run left one) and returns {"epochs", "test":
  {"accuracy", "macro_f1", "set_accuracy"}, "resumed_s" (training seconds spent before a resume,
  else 0)}; load(run_dir, camera_preset) returns it as a picklable policy.
  """

  fit: Callable
  load: Callable


def _round_flights(config: DaggerConfig, round_index: int, policy, teacher, workers: int,
                   executor: parallel.Executor, batch_flights: int = 1):
  if not config.model_flies(round_index) and config.oracle == "optimal":
    collect_config = CollectConfig(samples=config.round_samples(0), seed=config.seed, camera=config.camera,
                                   room=config.room, drone=config.drone, appearance=config.appearance)
    make = functools.partial(Collector, collect_config)
  else:
    make = functools.partial(DaggerFlyer, config, round_index, policy, teacher, batch_flights)
  return parallel.ordered(make, 0, workers=workers, name="DAgger worker", executor=executor,
                          ahead=2 * batch_flights)  # (a flight in lockstep waits for its slots' earlier ones)


def _write_round(config, round_index, policy, teacher, writer, workers, progress, executor,
                 batch_flights: int = 1) -> int:
  """Appends the round's flights until it holds its new samples; returns their flight count."""
  target = writer.n_samples + config.round_samples(round_index)
  if progress is not None:
    progress(round_index, writer.n_samples)  # the round starts
  flights = _round_flights(config, round_index, policy, teacher, workers, executor, batch_flights)
  n = 0
  try:
    for made in flights:
      if len(made) == 0:
        continue
      if made.size > target - writer.n_samples:  # (with a twin: one sample past the target at most)
        made = made.head(-(-(target - writer.n_samples) * len(made) // made.size))
      writer.append(made)  # and its twin
      n += 1
      if progress is not None:
        progress(round_index, writer.n_samples)
      if writer.n_samples >= target:
        break
  finally:
    flights.close()
  return n


def run(config: DaggerConfig, out, learner: Learner, workers: int = 1, progress=None, log=print,
        executor: parallel.Executor = parallel.LOCAL, batch_flights: int = 1) -> dict:
  """Runs (or resumes) the rounds; returns the dagger.json contents.

  learner: trains and loads the models (see Learner).
  batch_flights: flights each worker flies in lockstep with a model that batches (the same flights).
  progress: called as progress(round, samples in the file) when a round starts and after each flight.
  """
  out = pathlib.Path(out)
  out.mkdir(parents=True, exist_ok=True)
  state_path, timing_path = out / "dagger.json", out / "dagger_timing.json"
  identity = config.identity()
  state = {"config": identity, "rounds": []}
  timing = []
  if state_path.exists():
    state = _read_state(state_path)
    if "train" not in state["config"]:
      raise ValueError(f"{out} holds a DAgger run of tello-mj before 0.1.0 (its training settings not under "
                       "'train'), which cannot be resumed; use another --out")
    if state["config"] != json.loads(json.dumps(identity)):
      raise ValueError(f"{out} holds a DAgger run with other settings; use the same options "
                       "(--rounds may grow), or another --out")
    try:
      timing = json.loads(timing_path.read_text()) if timing_path.exists() else []
    except (json.JSONDecodeError, UnicodeDecodeError):
      timing = []  # timings only: a damaged file is started again
  done = state["rounds"]
  file_config = {"camera": dataclasses.asdict(config.camera), "dagger": identity}
  shape = (config.camera.height, config.camera.width)
  with DatasetWriter(out / "data.h5", file_config, shape) as writer:
    collected = _collected(out / f"round_{len(done)}", writer, done[-1]["flights"] if done else 0)
  teacher = None if config.teacher is None else learner.load(pathlib.Path(config.teacher), config.camera.preset)
  for r in range(len(done), config.rounds):
    t0 = time.perf_counter()
    run_dir = out / f"round_{r}"
    previous = (None if config.init is None else pathlib.Path(config.init)) if r == 0 else out / f"round_{r - 1}"
    if collected is None:
      shutil.rmtree(run_dir, ignore_errors=True)  # an unfinished round starts over
      model = learner.load(previous, config.camera.preset) if config.model_flies(r) else None
      with DatasetWriter(out / "data.h5", file_config, shape) as writer:
        new_flights = _write_round(config, r, model, teacher, writer, workers, progress, executor, batch_flights)
        collected = {"samples": writer.n_samples, "flights": writer.n_flights, "new_flights": new_flights,
                     "data_s": time.perf_counter() - t0}
      run_dir.mkdir(parents=True, exist_ok=True)
      files.write_json(run_dir / "collected.json", collected, then=RESUME)
    else:
      log(f"round {r}: its {collected['samples'] - (done[-1]['samples'] if done else 0):,} samples are in "
          f"{out / 'data.h5'}; its training goes on from where it stopped")
    samples, flights, new_flights, data_s = (collected[k] for k in ("samples", "flights", "new_flights", "data_s"))
    collected = None  # the next round collects its own
    t1 = time.perf_counter()
    result = learner.fit(out / "data.h5", run_dir, previous, config)
    t2 = time.perf_counter()
    train_s = t2 - t1 + result.get("resumed_s", 0.0)
    eval_config = evaluate.EvalConfig(flights=config.eval_flights, seed=config.eval_seed,
                                      camera=config.camera, room=config.room, drone=config.drone,
                                      max_commands=config.max_commands, appearance=config.appearance)
    records = evaluate.run(eval_config, learner.load(run_dir, config.camera.preset), workers=workers,
                           executor=executor, batch_flights=batch_flights)
    summary = report.summarize(records, {})
    t3 = time.perf_counter()
    test = result["test"]
    done.append({"round": r, "beta": config.oracle_share(r), "samples": samples,
                 "flights": flights, "new_flights": new_flights, "epochs": result["epochs"],
                 "test_accuracy": test["accuracy"], "test_macro_f1": test["macro_f1"],
                 "test_set_accuracy": test["set_accuracy"], "outcomes": summary["outcomes"],
                 "landed_no_obstacles": summary["by_obstacles"][0]["landed_on_platform"]})
    timing.append({"round": r, "data_s": data_s, "train_s": train_s, "eval_s": t3 - t2})
    files.write_json(state_path, state, then=RESUME)
    files.write_json(timing_path, timing, then=RESUME)
    files.write_png(out / "dagger.png", report.dagger_curve(done))
    o = summary["outcomes"]
    log(f"round {r}: {samples:,} samples; landed {100 * o['landed_on_platform']:.1f}%, crashed "
        f"{100 * o['crashed']:.1f}% of {config.eval_flights} test flights; set accuracy "
        f"{100 * test['set_accuracy']:.1f}%{report.by_look(test)}")
  return state


def _collected(run_dir: pathlib.Path, writer: DatasetWriter, finished_flights: int) -> dict | None:
  """Cuts the file back to its finished rounds' flights, or to the next round's as well where its
  collected.json says they were all written (and they are still there): then returns that."""
  try:
    collected = json.loads((run_dir / "collected.json").read_text())
  except (OSError, json.JSONDecodeError, UnicodeDecodeError):
    collected = None
  if collected is not None and writer.n_flights >= collected["flights"] > finished_flights:
    writer.truncate(collected["flights"])
    if writer.n_samples == collected["samples"]:
      return collected
  writer.truncate(finished_flights)  # cut an unfinished round's samples
  return None


def _read_state(path: pathlib.Path) -> dict:
  """dagger.json of a run to resume; ValueError naming the file when it is not one."""
  try:
    state = json.loads(path.read_text())
  except (json.JSONDecodeError, UnicodeDecodeError) as e:
    raise ValueError(f"{path} is not JSON ({e}); it is not a DAgger state file: use another --out") from None
  if not (isinstance(state, dict) and isinstance(state.get("config"), dict)
          and isinstance(state.get("rounds"), list)):
    raise ValueError(f"{path} is not a DAgger state file (an object with 'config' and 'rounds'); "
                     "use another --out")
  return state
