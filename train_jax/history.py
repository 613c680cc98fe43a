"""The cheap alternative to memory: the thesis network given more of the flight's past, a longer
command history (the last K commands) and/or F stacked frames (this image and the F - 1 before it,
as input channels). `tello-mj train --arch history`; it measures what the recurrent pilot gains
from a real memory.

A sample's context comes from its own flight: command k back is -1 (none) before the flight's
start, and a frame before the start repeats the flight's first image, exactly as `HistoryState`
builds it while flying.
"""

import numpy as np

from tello_mj.pipeline.dataset import Dataset, DatasetError
from train_jax import loss, model
from train_jax.batches import check_batch


def context(flight_lengths: np.ndarray, prev_commands: np.ndarray, n_prev: int, frames: int):
  """For samples stored flight after flight (`flight_lengths` of them each): the (N, frames) row of
  each sample's frames (its own first, clamped at its flight's first row) and its (N, n_prev)
  previous commands (the last first; -1 before the flight's start).

  The stored (N, 2) `prev_commands` hold commands 1 and 2 back; command k > 2 back is the second
  one stored k - 2 rows earlier in the same flight.
  """
  n = int(np.sum(flight_lengths))
  starts = np.repeat(np.cumsum(flight_lengths) - flight_lengths, flight_lengths)
  rows = np.arange(n)
  frame_rows = np.maximum(rows[:, None] - np.arange(frames)[None], starts[:, None])
  commands = np.full((n, n_prev), -1, np.int32)
  commands[:, :2] = prev_commands
  for k in range(3, n_prev + 1):
    source = rows - (k - 2)
    inside = source >= starts
    commands[inside, k - 1] = prev_commands[source[inside], 1]
  return frame_rows, commands


class HistoryBatches:
  """One split of `data` in memory with each sample's context (`context`); batches as the thesis
  network's, with images (B, F, H, W) (or (B, H, W) for one frame) and prev_commands (B, K).

  Epoch e is shuffled by `default_rng([seed, e])`; `epoch(None)` is file order.
  """

  def __init__(self, data: Dataset, split: str, batch: int, arch: model.Architecture, seed: int = 0):
    self.batch, self.seed, self.frames = batch, seed, arch.frames
    flights = data.flights[data.split_flights(split)]
    if not len(flights):
      raise DatasetError(f"the {split} split of {data.path} is empty; collect more flights")
    indices = data.split_indices(split)
    check_batch(batch, len(indices), split, data.path)
    self.rows = data.read(indices)
    self.frame_rows, self.rows["prev_commands"] = context(flights["n_samples"], self.rows["prev_commands"],
                                                          arch.n_prev, arch.frames)

  def __len__(self) -> int:
    return len(self.frame_rows)

  def take(self, index: np.ndarray) -> dict:
    out = {k: v[index] for k, v in self.rows.items() if k != "images"}
    images = self.rows["images"]
    out["images"] = images[index] if self.frames == 1 else images[self.frame_rows[index]]
    return out

  def epoch(self, e: int | None):
    order = np.arange(len(self)) if e is None else np.random.default_rng([self.seed, e]).permutation(len(self))
    for i in range(0, len(order), self.batch):
      yield self.take(np.sort(order[i:i + self.batch]) if e is None else order[i:i + self.batch])


def evaluate(params, batches: HistoryBatches, batch: int = 256) -> dict:
  """loss.evaluate's metrics for a history network on one split held in memory."""
  return loss.evaluate_rows(params, (batches.take(np.arange(i, min(i + batch, len(batches))))
                                      for i in range(0, len(batches), batch)), batch=batch)


class HistoryState:
  """A history network's context while flying B flights: the last K commands and F - 1 frames,
  built from each step's observation as `context` builds it from a file. `None` before a flight."""

  def __init__(self, n_prev: int, frames: int):
    self.n_prev, self.frames = n_prev, frames
    self.commands = self.images = None

  def step(self, images: np.ndarray, prev_commands: np.ndarray, starts=None):
    """This step's (images (B, [F,] H, W), prev_commands (B, K)) for (B, H, W) images and the
    observation's (B, 2) previous commands; remembers them for the next step. `starts`: a (B,)
    bool of the rows whose flight begins now (all of them at the first step)."""
    if self.commands is None or len(self.commands) != len(images):
      self.commands = np.full((len(images), self.n_prev), -1, np.int32)
      self.images = np.repeat(images[:, None], self.frames, axis=1)
    elif starts is not None and np.any(starts):
      self.commands[starts] = -1
      self.images[starts] = images[starts][:, None]
    self.commands = np.concatenate([prev_commands[:, :2], self.commands[:, 1:self.n_prev - 1]], axis=1)
    self.images = np.concatenate([images[:, None], self.images[:, :self.frames - 1]], axis=1)
    return (self.images[:, 0] if self.frames == 1 else self.images), self.commands
