"""Whole flights as training batches for the recurrent pilot: a split's flights held in memory,
shuffled per epoch, padded to a common length with a mask; and the loss, step and metrics on them.

The state is never stored: every batch runs the GRU from h = 0 at each flight's first sample
(backpropagation through the whole flight, at most `max_commands` steps).
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np

from tello_mj.pipeline.dataset import Dataset, DatasetError
from train_jax import adam, recurrent, train

PAD_TO = 8  # flights are padded to a multiple of this many steps (fewer shapes to compile)


class FlightBatches:
  """The flights of one split, in memory, as padded batches of `batch` flights.

  Epoch e is shuffled by `default_rng([seed, e])` (None: file order), so a resumed run sees the same
  batches. Each batch: images (B, T, H, W) uint8, sensors (B, T, 3), prev_commands (B, T, 2),
  labels (B, T), optimal (B, T) (padding: the label's bit), mask (B, T) float.
  """

  def __init__(self, data: Dataset, split: str, batch: int):
    self.batch = batch
    flights = data.flights[data.split_flights(split)]
    if not len(flights):
      raise DatasetError(f"the {split} split of {data.path} is empty; collect more flights")
    indices = data.split_indices(split)
    rows = data.read(indices)  # (with the label's bit as the optimal set of a version 1 file)
    starts = np.concatenate([[0], np.cumsum(flights["n_samples"])[:-1]])
    self.flights = [{k: v[s:s + n] for k, v in rows.items()} for s, n in zip(starts, flights["n_samples"])]
    self.n_samples = int(flights["n_samples"].sum())

  def __len__(self) -> int:
    return self.n_samples

  def epoch(self, e: int | None, seed: int = 0):
    order = np.arange(len(self.flights)) if e is None else np.random.default_rng([seed, e]).permutation(
        len(self.flights))
    for i in range(0, len(order), self.batch):
      yield pad([self.flights[j] for j in order[i:i + self.batch]], self.batch)


def pad(flights: list[dict], batch: int) -> dict:
  """`flights` (dicts of per-step columns) as one batch of `batch` rows padded to a multiple of
  PAD_TO steps; missing rows and steps are zeros with mask 0."""
  t = -(-max(len(f["labels"]) for f in flights) // PAD_TO) * PAD_TO
  first = flights[0]
  out = {k: np.zeros((batch, t, *v.shape[1:]), v.dtype) for k, v in first.items()}
  out["mask"] = np.zeros((batch, t), np.float32)
  for i, f in enumerate(flights):
    n = len(f["labels"])
    for k, v in f.items():
      out[k][i, :n] = v
    out["mask"][i, :n] = 1.0
  return train.with_targets(out)


def loss_fn(params, batch: dict, weights: jax.Array, l2: float, target: str = "label") -> jax.Array:
  """Mean over the batch's real steps of class-weighted cross-entropy (of the label, or of the
  optimal set for target "set", as train.loss_fn), plus l2 * sum of squared input and output
  kernels (biases and recurrent kernels excluded)."""
  logits = recurrent.apply(params, batch["images"], batch["sensors"], batch["prev_commands"], batch["mask"] > 0)
  data = train.weighted_nll(jax.nn.log_softmax(logits), batch, weights, target)
  kernels = [w for w, _ in params["conv"]] + [params["gru"][f"W_{g}"] for g in recurrent.GATES] + [params["out"][0][0]]
  return data + l2 * sum(jnp.sum(k * k) for k in kernels)


@functools.partial(jax.jit, static_argnames=("l2", "lr", "target"))
def train_step(state: adam.AdamState, batch: dict, weights, l2: float, lr: float, target: str = "label"):
  loss, grads = jax.value_and_grad(loss_fn)(state.params, batch, weights, l2, target)
  return adam.update(grads, state, lr=lr), loss


@jax.jit
def predict(params, batch: dict) -> jax.Array:
  return jnp.argmax(recurrent.apply(params, batch["images"], batch["sensors"], batch["prev_commands"],
                                    batch["mask"] > 0), axis=-1)


def evaluate(params, flights: FlightBatches) -> dict:
  """Metrics (metrics.summary) of the model on every real step of `flights`, plus `set_accuracy`."""
  labels, predictions, optimal = [], [], []
  for batch in flights.epoch(None):
    real = batch["mask"] > 0
    predictions.append(np.asarray(predict(params, batch))[real])
    labels.append(batch["labels"][real].astype(np.int64))
    optimal.append(batch["optimal"][real].astype(np.int64))
  return train.scores(labels, predictions, optimal)
