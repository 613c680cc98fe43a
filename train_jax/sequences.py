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
from train_jax import adam, augment, contrast, loss, metrics, recurrent

PAD_TO = 8  # flights are padded to a multiple of this many steps (fewer shapes to compile)
PACK = 32  # the encoder's inputs: the batch's real steps, padded to a multiple of this many (of
# about an eighth of the (B, T) grid for long flights: each shape is compiled code, and a process
# holding hundreds of them ran out of memory maps in a DAgger run)
POOL = 16  # a shuffled epoch sorts each POOL batches' flights by length: ~80% of the padded steps
# are real on oracle flights, ~58% with plain shuffling (docs/decisions.md)


class FlightBatches:
  """The flights of one split, in memory, as padded batches of `batch` flights.

  Epoch e is shuffled by `default_rng([seed, e])` (None: file order), so a resumed run sees the same
  batches; flights of similar length share a batch (`epoch`). Each batch is `pad`'s. `twins`: for
  each flight, the row of its grey twin in `flights` (-1: none; dagger --twins writes them), which a
  shuffled epoch then puts in the same batch, B/2 rows below it (`twin_kl`); a flight without one
  (or a twin without its flight in the split) has an empty row there. `grey`: for each flight,
  whether it is a grey twin (None: unknown), which `evaluate` scores apart from the drawn looks.
  """

  def __init__(self, flights: list[dict], batch: int, twins: np.ndarray | None = None,
               grey: np.ndarray | None = None):
    if twins is not None and batch % 2:
      raise ValueError(f"batches of flights and their twins need an even batch size, got {batch}")
    if grey is not None and np.shape(grey) != (len(flights),):
      raise ValueError(f"grey must be {len(flights)} bools, one a flight")
    self.flights, self.batch, self.twins, self.grey = flights, batch, twins, grey
    self.n_samples = sum(len(f["labels"]) for f in flights)

  @classmethod
  def read(cls, data: Dataset, split: str, batch: int, twins: bool = False, norm: str = "none",
           mark_twins: bool = False) -> "FlightBatches":
    """The flights of `split` of `data` (`twins`: each paired with its grey twin where the split
    holds both; DatasetError where it holds no pair), their frames through `contrast.apply(norm)`;
    `mark_twins`: each step with a column augment.GREY_TWIN, true in grey twins (dagger --twins)."""
    flights = data.flights[data.split_flights(split)]
    if not len(flights):
      raise DatasetError(f"the {split} split of {data.path} is empty; collect more flights")
    rows = data.read(data.split_indices(split))  # (with the label's bit as the optimal set of a version 1 file)
    rows["images"] = contrast.apply(rows["images"], norm)
    starts = np.concatenate([[0], np.cumsum(flights["n_samples"])[:-1]])
    grey = flights["twin_of"] >= 0  # dagger twins: the grey twins
    if mark_twins:
      if not grey.any():
        raise DatasetError(f"the {split} split of {data.path} holds no grey twin to keep sharp; "
                           "collect it with dagger --oracle teacher --twins")
      rows[augment.GREY_TWIN] = np.repeat(grey, flights["n_samples"])
    pairs = twin_rows(flights) if twins else None
    if pairs is not None and not (pairs >= 0).any():
      raise DatasetError(f"the {split} split of {data.path} holds no flight with its grey twin; "
                         "collect it with dagger --oracle teacher --twins")
    return cls([{k: v[s:s + n] for k, v in rows.items()} for s, n in zip(starts, flights["n_samples"])], batch,
               pairs, grey)

  def __len__(self) -> int:
    return self.n_samples

  def epoch(self, e: int | None, seed: int = 0):
    """Padded batches (`pad`) in file order (e None), or shuffled (`_order`)."""
    for rows in self._order(e, seed):
      yield self._batch(rows)

  def _order(self, e: int | None, seed: int = 0) -> list[np.ndarray]:
    """Each batch's flights: in file order (e None), or pools of POOL batches' flights drawn at
    random, each pool's flights sorted by length into batches (less padding), in random order."""
    if e is None:
      return [np.arange(i, min(i + self.batch, len(self.flights))) for i in range(0, len(self.flights), self.batch)]
    rng = np.random.default_rng([seed, e])
    units, size = self._units(), self.batch if self.twins is None else self.batch // 2
    order, lengths = rng.permutation(len(units)), np.array([len(self.flights[u[0]]["labels"]) for u in units])
    batches = []
    for i in range(0, len(order), size * POOL):
      pool = order[i:i + size * POOL]
      pool = pool[np.argsort(lengths[pool], kind="stable")]
      for j in range(0, len(pool), size):
        chunk = units[pool[j:j + size]]  # a short last one (with twins: filled with empty rows, -1)
        batches.append((chunk if self.twins is None else np.pad(chunk, ((0, size - len(chunk)), (0, 0)),
                                                                 constant_values=-1)).T.ravel())
    return [batches[k] for k in rng.permutation(len(batches))]

  def _units(self) -> np.ndarray:
    """(U, 1) flight rows, or (U, 2) rows of a flight and its twin (-1: none) where `twins`."""
    if self.twins is None:
      return np.arange(len(self.flights))[:, None]
    paired = self.twins[self.twins >= 0]
    alone = np.setdiff1d(np.flatnonzero(self.twins < 0), paired)  # neither a flight with a twin nor one's twin
    return np.concatenate([np.stack([np.flatnonzero(self.twins >= 0), paired], 1),
                           np.stack([alone, np.full(len(alone), -1)], 1)]).astype(np.int64)

  def _batch(self, rows: np.ndarray) -> dict:
    empty = {k: v[:0] for k, v in self.flights[0].items()}
    return pad([self.flights[j] if j >= 0 else empty for j in rows], self.batch)


def pad(flights: list[dict], batch: int) -> dict:
  """`flights` (dicts of per-step columns) as one batch of `batch` rows padded to a multiple of
  PAD_TO steps: labels, optimal and mask (B, T) (missing rows and steps: zeros, mask 0); the
  encoder's inputs (images, sensors, prev_commands; augment.GREY_TWIN where the flights have it)
  packed, real steps only, to a multiple of PACK rows (or of about an eighth of B * T, whichever is
  more), with `where` their flat index in (B, T) (recurrent.apply_packed)."""
  t = -(-max(len(f["labels"]) for f in flights) // PAD_TO) * PAD_TO
  out = {k: np.zeros((batch, t), flights[0][k].dtype) for k in ("labels", "optimal")}
  out["mask"] = np.zeros((batch, t), np.float32)
  n = sum(len(f["labels"]) for f in flights)
  step = PACK * max(1, round(batch * t / 8 / PACK))  # at most ~8 packed sizes per step count
  size = -(-n // step) * step
  packed = ("images", "sensors", "prev_commands") + ((augment.GREY_TWIN,) if augment.GREY_TWIN in flights[0] else ())
  for k in packed:
    v = np.concatenate([f[k] for f in flights])
    out[k] = np.concatenate([v, np.zeros((size - n, *v.shape[1:]), v.dtype)])
  out["where"] = np.full(size, batch * t, np.int32)
  start = 0
  for i, f in enumerate(flights):
    steps = len(f["labels"])
    out["labels"][i, :steps], out["optimal"][i, :steps] = f["labels"], f["optimal"]
    out["mask"][i, :steps] = 1.0
    out["where"][start:start + steps] = i * t + np.arange(steps)
    start += steps
  return loss.with_targets(out)


def normalised(batches, norm: str):
  """`batches` (`pad`'s) with their frames through `contrast.apply(norm)` (after any augmentation)."""
  for batch in batches:
    yield batch if norm == "none" else {**batch, "images": contrast.apply(batch["images"], norm)}


def twin_rows(flights: np.ndarray) -> np.ndarray:
  """For each row of a flights table, the position of its grey twin in it (-1: none): the row whose
  `twin_of` is its index."""
  where = {int(of): i for i, of in enumerate(flights["twin_of"]) if of >= 0}
  return np.array([where.get(int(k), -1) for k in flights["index"]], np.int64)


def twin_kl(logits: jax.Array, mask: jax.Array) -> jax.Array:
  """Mean over the steps a flight shares with its grey twin of KL(twin's policy || flight's): rows
  [:B/2] of the (B, T, 5) logits the flights, [B/2:] their twins (FlightBatches with twins), which
  the gradient leaves as they are, so each room's look learns to act as its grey twin does."""
  half = logits.shape[0] // 2
  log_q = jax.nn.log_softmax(logits[:half])
  log_p = jax.lax.stop_gradient(jax.nn.log_softmax(logits[half:]))
  both = mask[:half] * mask[half:]
  kl = jnp.sum(jnp.exp(log_p) * (log_p - log_q), axis=-1)
  return jnp.sum(both * kl) / jnp.maximum(jnp.sum(both), 1.0)


def _logits(params, batch: dict) -> jax.Array:
  return recurrent.apply_packed(params, batch["images"], batch["sensors"], batch["prev_commands"],
                                batch["where"], batch["mask"] > 0)


def loss_fn(params, batch: dict, weights: jax.Array, l2: float, target: str = "label",
            consistency: float = 0.0) -> jax.Array:
  """Mean over the batch's real steps of class-weighted cross-entropy (of the label, or of the
  optimal set for target "set", as loss.loss_fn), plus l2 * sum of squared input and output
  kernels (biases and recurrent kernels excluded), plus consistency * `twin_kl` (batches of
  flights and their twins)."""
  logits = _logits(params, batch)
  data = loss.weighted_nll(jax.nn.log_softmax(logits), batch, weights, target)
  if consistency:
    data = data + consistency * twin_kl(logits, batch["mask"])
  kernels = [w for w, _ in params["conv"]] + [params["gru"][f"W_{g}"] for g in recurrent.GATES] + [params["out"][0][0]]
  return data + l2 * sum(jnp.sum(k * k) for k in kernels)


@functools.partial(jax.jit, static_argnames=("l2", "lr", "target", "consistency"))
def train_step(state: adam.AdamState, batch: dict, weights, l2: float, lr: float, target: str = "label",
               consistency: float = 0.0):
  loss, grads = jax.value_and_grad(loss_fn)(state.params, batch, weights, l2, target, consistency)
  return adam.update(grads, state, lr=lr), loss


@jax.jit
def predict(params, batch: dict) -> jax.Array:
  return jnp.argmax(_logits(params, batch), axis=-1)


def evaluate(params, flights: FlightBatches) -> dict:
  """Metrics (metrics.summary) of the model on every real step of `flights`, plus `set_accuracy`;
  where they hold both grey twins and drawn looks (`flights.grey`), `set_accuracy_looks` and
  `set_accuracy_grey_twins`: the same on the steps of either kind alone."""
  labels, predictions, optimal, grey = [], [], [], []
  for rows in flights._order(None):  # (`epoch(None)`'s batches, with the flights in each)
    batch = flights._batch(rows)
    real = batch["mask"] > 0
    predictions.append(np.asarray(predict(params, batch))[real])
    labels.append(batch["labels"][real].astype(np.int64))
    optimal.append(batch["optimal"][real].astype(np.int64))
    if flights.grey is not None:
      kind = np.zeros(len(real), bool)
      kind[:len(rows)] = flights.grey[rows]
      grey.append(np.broadcast_to(kind[:, None], real.shape)[real])
  out = loss.scores(labels, predictions, optimal)
  grey = np.concatenate(grey) if grey else np.zeros(0, bool)
  if grey.any() and not grey.all():
    optimal, predictions = np.concatenate(optimal), np.concatenate(predictions)
    out["set_accuracy_looks"] = metrics.set_accuracy(optimal[~grey], predictions[~grey])
    out["set_accuracy_grey_twins"] = metrics.set_accuracy(optimal[grey], predictions[grey])
  return out
