"""A trained model as a policy: `Policy` maps (image, sensors, previous commands) to a command;
`ModelPolicy` is the same model as a flight policy (tello_mj.pipeline.flight) for eval, fly, DAgger.
A recurrent model (train_jax.recurrent) keeps its GRU state between the calls of one flight, a
history model (train_jax.history) its last commands and frames; `reset()` starts the next flight
afresh. Both pickle with their weights, so worker processes
get the model without reading it again."""

import json
import pathlib

import jax
import jax.numpy as jnp
import numpy as np

from tello_mj.pipeline import flight
from tello_mj.sim.config import CameraConfig
from train_jax import checkpoint, contrast, history, model, recurrent


@jax.jit
def _logits(params, images, sensors, prev_commands):
  return model.apply(params, images, sensors, prev_commands)


@jax.jit
def _step(params, state, starts, images, sensors, prev_commands):
  """recurrent.step from `state`, the rows where `starts` is True from the initial state instead."""
  state = jnp.where(starts[:, None], recurrent.initial_state(params, state.shape[0]), state)
  return recurrent.step(params, state, images, sensors, prev_commands)


def _expected(arch: dict):
  """The architecture a model.json describes: the thesis network (with its command history and
  frames), or the recurrent one (with its input normalisation); either with its encoder's filters
  (`train --filters`)."""
  filters = arch.get("filters", model.Architecture.filters)
  filters = tuple(filters) if isinstance(filters, (list, tuple)) else ()  # () or a bad list: refused below
  if "hidden" in arch:
    try:
      return recurrent.RecurrentArchitecture(height=arch.get("height", 0), width=arch.get("width", 0),
                                             hidden=arch["hidden"], n_prev=arch.get("n_prev", 2), filters=filters,
                                             input_norm=arch.get("input_norm", "none"))
    except (TypeError, ValueError):
      return recurrent.RecurrentArchitecture(height=0, width=0)  # refused below
  try:
    return model.Architecture(height=arch.get("height", 0), width=arch.get("width", 0),
                              n_prev=arch.get("n_prev", 2), frames=arch.get("frames", 1), filters=filters)
  except (TypeError, ValueError):
    return model.Architecture(height=0, width=0)  # refused below


class Policy:
  """Loads runs/NAME (model.npz + model.json). Calls are jitted; the first one compiles.

  A recurrent or history model remembers the flight it is called on: call `reset()` before each
  new flight (`ModelPolicy`, eval and dagger do it), or its memory of the last one carries over.

  Args:
    directory: the run directory.
    camera: when given, the camera preset the caller renders with; a model trained on another one
      is refused (its images would look different).
  """

  def __init__(self, directory: pathlib.Path, camera: str | None = None):
    self.params, self.card = checkpoint.load_model(directory)
    arch = self.card.get("architecture", {})
    expected = _expected(arch)
    if arch != json.loads(json.dumps(expected.to_dict())):  # as model.json stores it
      raise checkpoint.CheckpointError(f"{directory}: architecture {arch} is not a network "
                                       "this tello-mj runs; train it again")
    self.recurrent = isinstance(expected, recurrent.RecurrentArchitecture)
    init = recurrent.init if self.recurrent else model.init
    shapes = jax.tree_util.tree_map(lambda a: a.shape, self.params)
    want = jax.tree_util.tree_map(lambda a: a.shape,  # (shapes only: traced, nothing drawn or compiled)
                                  jax.eval_shape(lambda: init(jax.random.PRNGKey(0), expected)))
    if shapes != want:
      raise checkpoint.CheckpointError(f"{directory}: model.npz does not match model.json's architecture")
    trained_on = self.card.get("camera", {}).get("preset")
    if camera is not None and trained_on != camera:
      raise checkpoint.CheckpointError(f"{directory} was trained on the {trained_on!r} camera, not "
                                       f"{camera!r}; use that camera or another model")
    self.image_shape = (expected.height, expected.width)
    self.input_norm = getattr(expected, "input_norm", "none")  # (train_jax.contrast; the thesis network: none)
    self.history = (None if self.recurrent or (expected.n_prev, expected.frames) == (2, 1)
                    else (expected.n_prev, expected.frames))
    self.state = None  # the flights in progress: the GRU's (B, hidden) or a HistoryState; None at a start

  def reset(self) -> None:
    """Forget the flights in progress (a recurrent model's next call starts from h = 0)."""
    self.state = None

  def logits(self, images, sensors, prev_commands, starts=None) -> np.ndarray:
    """(B, 5) float32 logits for (B, H, W) uint8 images, (B, 3) sensors, (B, 2) previous commands.
    A recurrent or history model takes these as the next step of B flights and keeps their state;
    `starts`, a (B,) bool, marks the rows whose flight begins with this step (their state starts
    afresh; all rows where the batch size changed or after `reset`). A row's logits depend on
    that row only."""
    images = np.asarray(images)
    if images.shape[1:] != self.image_shape:
      raise ValueError(f"images must be {self.image_shape}, got {images.shape[1:]}")
    sensors, prev_commands = np.asarray(sensors, np.float32), np.asarray(prev_commands, np.int32)
    if self.history is not None:
      if self.state is None:
        self.state = history.HistoryState(*self.history)
      images, prev_commands = self.state.step(images, prev_commands, starts)
    if not self.recurrent:
      return np.asarray(_logits(self.params, images, sensors, prev_commands))
    if self.state is None or self.state.shape[0] != len(images):
      self.state, starts = recurrent.initial_state(self.params, len(images)), np.ones(len(images), bool)
    elif starts is None:
      starts = np.zeros(len(images), bool)
    images = contrast.apply(images, self.input_norm)
    logits, self.state = _step(self.params, self.state, np.asarray(starts, bool), images, sensors, prev_commands)
    return np.asarray(logits)

  def batch(self, images, sensors, prev_commands, starts=None) -> np.ndarray:
    """(B,) int commands (the argmax of `logits`)."""
    return np.argmax(self.logits(images, sensors, prev_commands, starts), axis=1)

  @property
  def camera(self) -> CameraConfig:
    """The camera the model was trained on, at the network's input size."""
    preset = self.card.get("camera", {}).get("preset", "fisheye")
    return CameraConfig(preset=preset, width=self.image_shape[1], height=self.image_shape[0])

  def __getstate__(self) -> dict:
    return {**self.__dict__, "params": jax.tree_util.tree_map(np.asarray, self.params), "state": None}

  def __setstate__(self, state: dict) -> None:
    self.__dict__.update(state)
    self.params = jax.tree_util.tree_map(jnp.asarray, self.params)

  def __call__(self, image, sensors, prev_commands) -> int:
    return int(self.batch(np.asarray(image)[None], np.asarray(sensors)[None],
                          np.asarray(prev_commands)[None])[0])


class ModelPolicy(flight.Policy):
  """A trained model (run directory) as a flight policy; `reset` at a flight's start clears a
  recurrent or history model's state (the thesis network has none). Loaded once; copies for worker processes
  carry the weights."""

  def __init__(self, directory, camera: str | None = None):
    self.model = Policy(directory, camera=camera)
    self.name = str(directory)

  def reset(self) -> None:
    self.model.reset()

  @property
  def camera(self) -> CameraConfig:
    return self.model.camera

  def __call__(self, obs: flight.Observation) -> int:
    return self.model(obs.image, obs.sensors, obs.prev_commands)

  def batched(self, n: int) -> "BatchedModel":
    """The model flying `n` flights in lockstep (tello_mj.pipeline.lockstep)."""
    return BatchedModel(self.model, n)


class BatchedModel:
  """A model's commands for `n` flights at once, one state row per slot: `start(slot)` begins a
  flight in a slot, a call takes n observations (None for an empty slot) and gives n commands
  (-1 for an empty slot). Each row is the command the model gives that flight flown alone."""

  def __init__(self, model: Policy, n: int):
    self.model, self.n = model, n
    model.reset()
    self._starts = np.ones(n, bool)
    h, w = model.image_shape
    self._images = np.zeros((n, h, w), np.uint8)
    self._sensors = np.zeros((n, 3), np.float32)
    self._prev = np.full((n, 2), -1, np.int32)

  def start(self, slot: int) -> None:
    self._starts[slot] = True

  def __call__(self, observations) -> list[int]:
    if len(observations) != self.n:
      raise ValueError(f"expected {self.n} observations, got {len(observations)}")
    for slot, obs in enumerate(observations):
      if obs is not None:
        self._images[slot], self._sensors[slot], self._prev[slot] = obs.image, obs.sensors, obs.prev_commands
    commands = self.model.batch(self._images, self._sensors, self._prev, self._starts)
    self._starts[:] = False
    return [-1 if obs is None else int(c) for obs, c in zip(observations, commands)]
