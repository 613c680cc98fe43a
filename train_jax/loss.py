"""The loss and scoring primitives every training loop shares: class-weighted cross-entropy (of the
label, or of the optimal set) plus L2, the jitted Adam step and prediction of the thesis network,
padded batches with their targets, and the scores of a split."""

import functools

import jax
import jax.numpy as jnp
import numpy as np

from tello_mj.pipeline.dataset import Dataset, DatasetError, single_label_mask
from train_jax import adam, metrics, model


def loss_fn(params, batch: dict, weights: jax.Array, l2: float, dtype=jnp.float32,
            target: str = "label", forward=model.apply) -> jax.Array:
  """Mean over the batch's real rows of class-weighted cross-entropy, plus l2 * sum of squared
  kernels (biases excluded). `batch["mask"]` marks real rows (padding rows weigh 0).

  target "set": the cross-entropy of the optimal set, -log(sum of the probabilities of every
  optimal command, `batch["optimal"]` bits), still weighted by the single label's class.
  `forward` is the network (model.apply_reference in the benchmark's baseline).
  """
  logits = forward(params, batch["images"], batch["sensors"], batch["prev_commands"], dtype)
  data = weighted_nll(jax.nn.log_softmax(logits.astype(jnp.float32)), batch, weights, target)
  kernels = [w for w, _ in params["conv"]] + [w for w, _ in params["dense"]]
  return data + l2 * sum(jnp.sum(k * k) for k in kernels)


def weighted_nll(logp: jax.Array, batch: dict, weights: jax.Array, target: str) -> jax.Array:
  """Mean over the real rows (`batch["mask"]`) of the class-weighted negative log-likelihood of the
  label, or of the optimal set (`batch["optimal"]` bits) for target "set"; log-probabilities on the
  last axis, any leading shape (samples, or flights x steps)."""
  if target == "set":
    bits = (batch["optimal"][..., None] >> jnp.arange(logp.shape[-1])) & 1
    ce = -jax.nn.logsumexp(jnp.where(bits == 1, logp, -jnp.inf), axis=-1)
  else:
    ce = -jnp.take_along_axis(logp, batch["labels"][..., None], axis=-1)[..., 0]
  w = weights[batch["labels"]] * batch["mask"]
  return jnp.sum(w * ce) / jnp.maximum(jnp.sum(batch["mask"]), 1.0)


@functools.partial(jax.jit, static_argnames=("l2", "lr", "bf16", "target"))
def train_step(state: adam.AdamState, batch: dict, weights, l2: float, lr: float, bf16: bool,
               target: str = "label"):
  dtype = jnp.bfloat16 if bf16 else jnp.float32
  loss, grads = jax.value_and_grad(loss_fn)(state.params, batch, weights, l2, dtype, target)
  return adam.update(grads, state, lr=lr), loss


@functools.partial(jax.jit, static_argnames=("bf16",))
def predict(params, images, sensors, prev_commands, bf16: bool = False):
  dtype = jnp.bfloat16 if bf16 else jnp.float32
  return jnp.argmax(model.apply(params, images, sensors, prev_commands, dtype), axis=1)


def pad_batch(rows: dict, size: int) -> dict:
  """Pads a batch to `size` rows (zeros) and adds a float mask of the real rows."""
  n = len(rows["labels"])
  out = {k: np.concatenate([v, np.zeros((size - n, *v.shape[1:]), v.dtype)]) if n < size else v
         for k, v in rows.items()}
  out["mask"] = (np.arange(size) < n).astype(np.float32)
  return with_targets(out)


def with_targets(batch: dict) -> dict:
  """`batch` with int32 labels and previous commands, and optimal sets where padding (set 0, or no
  sets at all) gets the label's bit, so its (unused) set loss stays finite."""
  batch["labels"] = batch["labels"].astype(np.int32)
  batch["prev_commands"] = batch["prev_commands"].astype(np.int32)
  single = single_label_mask(batch["labels"]).astype(np.int32)
  optimal = batch["optimal"].astype(np.int32) if "optimal" in batch else single
  batch["optimal"] = np.where(optimal == 0, single, optimal)
  return batch


def evaluate(params, data: Dataset, split: str, bf16: bool = False, batch: int = 256) -> dict:
  """Metrics (metrics.summary) of the model on a split, streamed in file order, plus
  `set_accuracy`: the share of predictions inside the sample's optimal set."""
  result = evaluate_rows(params, data.batches(split, batch), bf16, batch)
  if result is None:
    raise DatasetError(f"the {split} split of {data.path} is empty; collect more flights")
  return result


def evaluate_rows(params, batches, bf16: bool = False, batch: int = 256) -> dict | None:
  """`scores` of the model's predictions on `batches` (dicts of at most `batch` rows, each padded
  to `batch`); None when there are none."""
  labels, predictions, optimal = [], [], []
  for rows in batches:
    padded = pad_batch(rows, batch)
    p = predict(params, padded["images"], padded["sensors"], padded["prev_commands"], bf16)
    predictions.append(np.asarray(p)[: len(rows["labels"])])
    labels.append(rows["labels"].astype(np.int64))
    optimal.append(rows["optimal"].astype(np.int64))
  return scores(labels, predictions, optimal) if labels else None


def scores(labels: list, predictions: list, optimal: list) -> dict:
  """metrics.summary of the concatenated labels and predictions, plus `set_accuracy`: the share
  of predictions inside the sample's optimal set."""
  predictions = np.concatenate(predictions)
  out = metrics.summary(metrics.confusion(np.concatenate(labels), predictions))
  out["set_accuracy"] = metrics.set_accuracy(np.concatenate(optimal), predictions)
  return out
