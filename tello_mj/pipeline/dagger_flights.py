"""The flights of a DAgger round (tello_mj.pipeline.dagger): the previous round's model flies, the
oracle sometimes acts, and every state the drone visits is labelled with the oracle's command and
optimal set."""

import copy
import time

import numpy as np

from tello_mj.oracle.labeller import optimal_set, search
from tello_mj.pipeline import flight, lockstep
from tello_mj.pipeline.collect import Flight
from tello_mj.pipeline.dataset import ROUND_STRIDE, TWIN_OFFSET
from tello_mj.pipeline.searching import SearchingOracle
from tello_mj.pipeline.teacher import Teacher
from tello_mj.sim.rig import Rig


class _DaggerPilot:
  """One DAgger flight's pilot: labels every state with the oracle's command and optimal set, then
  lets the oracle act with probability `beta` (drawn from the flight's `rng`), the learner (the
  model) otherwise. The model sees every state, so a model with memory keeps its own state through
  the oracle's steps. It gives up (ends the flight) where the platform can no longer be reached.
  `searcher`: a searching oracle (labels from what the camera has shown) or a teacher instead of
  the optimal-path search; it sees every state too. `learner` False: the oracle flies alone."""

  def __init__(self, learner: bool, beta: float, rng: np.random.Generator, start_path: list, searcher=None):
    self.learner, self.beta, self.rng, self.start_path = learner, beta, rng, start_path
    self.searcher = searcher
    self.labels, self.masks = [], []

  def label(self, obs: flight.Observation) -> int | None:
    """The oracle's command for the state (remembered with its optimal set), None where the model
    flew somewhere the platform cannot be reached from."""
    if self.searcher is not None:
      command, mask = self.searcher.label(obs)
    else:
      path = self.start_path if obs.step == 0 else search(obs.drone, obs.scene)[0]
      command, mask = (path[0], optimal_set(obs.drone, obs.scene, path)) if path else (None, 0)
    if command is not None:
      self.labels.append(command)
      self.masks.append(mask)
    return command

  def steps(self, rig: Rig, params, max_commands: int, k: int, seconds: dict):
    """flight.steps with this pilot acting: yields each observation the learner is asked about
    (every state the oracle labels), is sent the learner's command, returns the FlightLog. The
    oracle's time goes into seconds["policy"], as the learner's does."""
    if hasattr(self.searcher, "reset"):
      self.searcher.reset()
    flying = flight.steps(rig, params, max_commands, flight=k, seconds=seconds)
    try:
      obs = next(flying)
      while True:
        t0 = time.perf_counter()
        command = self.label(obs)
        seconds["policy"] += time.perf_counter() - t0
        action = command
        if command is not None and self.learner:
          learned = yield obs  # every step: a model with memory carries its state on
          action = command if self.rng.random() < self.beta else int(learned)
        obs = flying.send(action)
    except StopIteration as stop:
      return stop.value


class DaggerFlyer(Rig):
  """Makes round `r` flights by index (`config`: the run's dagger.DaggerConfig): `policy` (the
  previous round's model) flies, the oracle sometimes acts, every visited state gets the oracle's
  label and optimal set. Flight k of round r draws its room from `flight.dagger_rng(seed, r, k)`.
  `teacher`: the expert's model where the oracle is "teacher". `imap` flies a stream of flights
  `batch_flights` at a time (tello_mj.pipeline.lockstep) where the policy batches: each slot its
  own rig and teacher copy."""

  def __init__(self, config, round_index: int, policy, teacher=None, batch_flights: int = 1):
    super().__init__(config.room, config.drone, config.camera)
    self.config, self.round = config, round_index
    self.beta = config.oracle_share(round_index)
    self.policy, self.teacher = policy, teacher
    self.batch_flights = batch_flights
    self._teachers = [teacher]  # each slot's (a teacher keeps a flight's memory)

  def __call__(self, k: int) -> Flight:
    return self.flight(k)

  def imap(self, indices):
    """The flights of `indices`, in their order (each as `flight` makes it alone)."""
    n = self.batch_flights if self.policy is not None and lockstep.batches(self.policy) else 1
    rigs = self.sharing(n)
    while len(self._teachers) < n:
      self._teachers.append(None if self.teacher is None else copy.deepcopy(self.teacher))
    return lockstep.run(lambda k, seconds, slot: self.steps(k, seconds, rigs[slot], self._teachers[slot]), indices,
                        self.policy, n)

  def flight(self, k: int) -> Flight:
    return flight.fly_alone(lambda seconds: self.steps(k, seconds, self, self.teacher), self.policy)

  def steps(self, k: int, seconds: dict, rig: Rig, teacher):
    """Flight k on `rig` as a generator of the observations the learner is asked about, sent its
    commands (lockstep.run, flight.drive); returns the Flight."""
    c = self.config
    rng = flight.dagger_rng(c.seed, self.round, k)
    params, path, redraws = flight.solvable_scene(rng, rig, f"DAgger flight {k}", appearance=c.appearance)
    record = {"index": self.round * ROUND_STRIDE + k, "round": self.round, "seed": c.seed, "redraws": redraws,
              **rig.scene_columns(params, path)}
    searcher = (SearchingOracle(c.camera) if c.oracle == "searching" else Teacher(teacher, rig)
                if c.oracle == "teacher" else None)  # (None: the pilot asks the optimal-path search)
    pilot = _DaggerPilot(self.policy is not None, self.beta, rng, path, searcher)
    log = yield from pilot.steps(rig, params, c.max_commands, k, seconds)
    labels, masks = np.array(pilot.labels, np.int8), np.array(pilot.masks, np.uint8)
    twin = None
    if c.twins:
      twin = Flight({**record, "index": record["index"] + TWIN_OFFSET, "twin_of": record["index"]},
                    np.array(searcher.frames, np.uint8), log.sensors, log.prev_commands, labels, masks)
    return Flight(record, log.images, log.sensors, log.prev_commands, labels, masks, seconds=log.seconds,
                  poses=log.poses[:len(log)], twin=twin)
