"""Training: class-weighted cross-entropy + L2, a jitted Adam step, early stopping on validation
macro-F1, a resumable checkpoint after every epoch, and the final model with its metrics. The thesis
network learns from samples shuffled across flights; the recurrent one (`arch="recurrent"`) from
batches of whole flights (train_jax.sequences)."""

import hashlib
import json
import pathlib
import time

import jax
import jax.numpy as jnp
import numpy as np

from tello_mj.pipeline import configs, files
from tello_mj.pipeline.dataset import Dataset, DatasetError
from tello_mj.pipeline.progress import Progress, check_interrupt
from train_jax import adam, augment, compiled, history, metrics, model, recurrent, sequences
from train_jax import checkpoint as ckpt
from train_jax.batches import Batches
from train_jax.config import TrainConfig  # noqa: F401 (API)
from train_jax.loss import (  # noqa: F401 (API)
  evaluate,
  evaluate_rows,
  loss_fn,
  pad_batch,
  predict,
  scores,
  train_step,
  weighted_nll,
  with_targets,
)

SELECT_BY = {"label": "macro_f1", "set": "set_accuracy"}  # validation score that picks the best epoch


def dataset_hash(data: Dataset) -> str:
  """sha256 of what identifies a dataset's content: its config, sample count and flights table."""
  h = hashlib.sha256(json.dumps(data.config, sort_keys=True).encode())
  h.update(str(data.n_samples).encode())
  h.update(np.ascontiguousarray(data.flights).tobytes())
  return h.hexdigest()


def _run_identity(config: TrainConfig, data: Dataset, arch) -> dict:
  """What a resumed run must share with the interrupted one (all but the epoch budget)."""
  settings = {k: v for k, v in config.settings().items() if k != "epochs"}
  identity = {"settings": settings, "dataset": dataset_hash(data), "architecture": arch.to_dict()}
  return json.loads(json.dumps(identity))  # as the checkpoint stores it (lists, not tuples)


def run_epoch(state: adam.AdamState, batches, weights, config: TrainConfig, on_step=None):
  """One pass of `train_step` over `batches` (dicts of rows, padded here to config.batch_size).

  on_step: called as on_step(step, state, loss, rows in the batch) after each step.
  Returns (state, [loss of each step]).
  """
  losses = []
  for step, rows in enumerate(batches):
    state, loss = train_step(state, pad_batch(rows, config.batch_size), weights, config.l2, config.lr,
                             config.bf16, config.target)
    losses.append(loss)
    if on_step is not None:
      on_step(step, state, loss, len(rows["labels"]))
  return state, losses


def _augmented(c: TrainConfig, batches, e: int, flights: bool = False):
  """`batches` of epoch `e` through train_jax.augment where `c.augment` (`flights`: the recurrent
  pilot's batches of whole flights, one draw a flight)."""
  if not c.augment:
    return batches
  return (augment.flight_batches if flights else augment.batches)(batches, c.seed, e,
                                                                  augment.Photometric(blur=c.augment_blur))


class _Thesis:
  """What `fit` needs of the thesis network: samples shuffled across flights."""

  def __init__(self, config: TrainConfig, data: Dataset):
    self.config, self.data = config, data
    self.arch = model.Architecture(height=data.image_shape[0], width=data.image_shape[1], filters=config.filters)
    self.train = Batches(data, "train", config.batch_size, config.seed, config.cache_bytes)
    for split in ("val", "test"):
      if not len(data.split_indices(split)):
        raise DatasetError(f"the {split} split of {data.path} is empty; collect more flights")

  def init(self, key):
    return model.init(key, self.arch)

  def epoch(self, state, e: int, weights, show):
    rows = _augmented(self.config, self.train.epoch(e), e)
    return run_epoch(state, rows, weights, self.config, on_step=show)

  def evaluate(self, params, split: str) -> dict:
    return evaluate(params, self.data, split, self.config.bf16)


class _Recurrent:
  """What `fit` needs of the recurrent network: batches of whole flights (train_jax.sequences)."""

  def __init__(self, config: TrainConfig, data: Dataset):
    self.config, self.sequences = config, sequences
    self.arch = recurrent.RecurrentArchitecture(height=data.image_shape[0], width=data.image_shape[1],
                                                hidden=config.hidden, n_prev=config.prev_commands,
                                                filters=config.filters, input_norm=config.input_norm)
    self.train = sequences.FlightBatches.read(data, "train", config.batch_size, twins=config.consistency > 0,
                                              mark_twins=config.augment and config.augment_blur_on == "looks")
    self.splits = {split: sequences.FlightBatches.read(data, split, config.batch_size, norm=config.input_norm)
                   for split in ("val", "test")}

  def init(self, key):
    return recurrent.init(key, self.arch)

  def epoch(self, state, e: int, weights, show):
    c, losses = self.config, []
    batches = self.sequences.normalised(_augmented(c, self.train.epoch(e, c.seed), e, flights=True), c.input_norm)
    for step, batch in enumerate(batches):
      state, loss = self.sequences.train_step(state, batch, weights, c.l2, c.lr, c.target, c.consistency)
      losses.append(loss)
      show(step, state, loss, int(batch["mask"].sum()))
    return state, losses

  def evaluate(self, params, split: str) -> dict:
    return self.sequences.evaluate(params, self.splits[split])


class _History(_Thesis):
  """What `fit` needs of the history network: samples shuffled across flights, each with its
  flight's past commands and frames (train_jax.history); every split held in memory. Initialised
  and trained as the thesis network."""

  def __init__(self, config: TrainConfig, data: Dataset):  # (not _Thesis's: its splits are its own)
    self.config, self.history = config, history
    self.arch = model.Architecture(height=data.image_shape[0], width=data.image_shape[1],
                                   n_prev=config.history, frames=config.frames, filters=config.filters)
    self.splits = {split: history.HistoryBatches(data, split, config.batch_size if split == "train" else 1,
                                                 self.arch, config.seed) for split in SPLIT_NAMES}
    self.train = self.splits["train"]

  def evaluate(self, params, split: str) -> dict:
    return self.history.evaluate(params, self.splits[split])


SPLIT_NAMES = ("train", "val", "test")
RECIPES = {"thesis": _Thesis, "recurrent": _Recurrent, "history": _History}


def fit(config: TrainConfig, data_path, out, resume: bool = False, stream=None, init=None) -> dict:
  """Trains on `data_path`, writing runs files into `out`; returns the final metrics.

  Files: checkpoint.npz (every epoch; `resume=True` continues from it), history.json, and at the end
  model.npz + model.json (the best epoch by validation macro-F1, or set accuracy for target "set"),
  metrics.json, confusion.png. `init`: parameters to start from (default: Glorot by the seed), of
  this network or of one with fewer filters (checkpoint.starting_point).
  """
  out = pathlib.Path(out)
  out.mkdir(parents=True, exist_ok=True)
  compiled.use_disk_cache()  # the training step's shapes, compiled once for every run (train_jax.compiled)
  with Dataset(data_path) as data:
    recipe = RECIPES[config.arch](config, data)
    arch, train = recipe.arch, recipe.train
    identity = _run_identity(config, data, arch)
    weights = jnp.asarray(config.class_weights, jnp.float32)
    if resume:
      arrays, meta = ckpt.load_resume(out / "checkpoint.npz")
      if meta["identity"] != identity:
        raise ckpt.CheckpointError(f"{out}/checkpoint.npz comes from other settings or data; "
                                   "resume with the same options, or start a new --out")
      state = adam.AdamState(ckpt.unflatten(arrays, "p_"), ckpt.unflatten(arrays, "m_"),
                             ckpt.unflatten(arrays, "v_"), jnp.asarray(meta["step"], jnp.int32))
      best, history = ckpt.unflatten(arrays, "best_"), meta["history"]
      best_score, bad = meta["best_score"], meta["bad_epochs"]
    else:
      fresh = recipe.init(jax.random.PRNGKey(config.seed))
      state = adam.init(fresh if init is None else ckpt.starting_point(init, fresh))
      best, history, best_score, bad = state.params, [], -1.0, 0
    for epoch in range(len(history), config.epochs):
      if bad >= config.patience:
        break
      t0 = time.perf_counter()
      bar = Progress(len(train), f"epoch {epoch + 1}/{config.epochs}", stream=stream)
      seen = 0

      def show(step, state, loss, n_rows):
        nonlocal seen
        seen += n_rows
        check_interrupt()  # (a SIGINT the command line recorded: stop between batches)
        if step % 50 == 0 or seen == len(train):
          bar.update(seen, f"loss {float(loss):.4f}")
          compiled.free_if_near_limit()  # a process out of memory maps dies (train_jax.compiled)

      state, losses = recipe.epoch(state, epoch, weights, show)
      bar.close()
      seconds = time.perf_counter() - t0
      val = recipe.evaluate(state.params, "val")
      if val[SELECT_BY[config.target]] > best_score:
        best, best_score, bad = state.params, val[SELECT_BY[config.target]], 0
      else:
        bad += 1
      history.append({"epoch": epoch + 1, "loss": float(np.mean(np.asarray(jnp.stack(losses)))),
                      "val_accuracy": val["accuracy"], "val_macro_f1": val["macro_f1"],
                      "val_set_accuracy": val["set_accuracy"], "seconds": seconds, "samples_per_s": seen / seconds,
                      **{f"val_{k}": v for k, v in val.items() if k.startswith("set_accuracy_")}})  # by look
      ckpt.save_resume(out / "checkpoint.npz", ckpt.resume_arrays(state, best),
                       {"identity": identity, "step": int(state.step), "history": history,
                        "best_score": best_score, "bad_epochs": bad})
      files.write_json(out / "history.json", history, then=ckpt.RESUME)
    test = recipe.evaluate(best, "test")
    card = {"architecture": arch.to_dict(), "input": {"height": arch.height, "width": arch.width},
            "camera": data.config.get("camera", {}), "appearance": data.appearance, "dataset": {"path": str(data_path),
            "hash": identity["dataset"], "samples": data.n_samples, "flights": len(data.flights)},
            "train": identity["settings"], "config": configs.fields_of(config), "epochs": len(history),
            "selected_by": f"val_{SELECT_BY[config.target]}", f"best_val_{SELECT_BY[config.target]}": best_score,
            "test": {k: test[k] for k in ("accuracy", "macro_f1", "set_accuracy")},
            "parameters": model.count_params(best), **({"kind": config.arch} if config.arch != "thesis" else {})}
    ckpt.save_model(out, best, card)
    files.write_json(out / "metrics.json", {"split": "test", **test}, then=ckpt.RETRAIN)
    files.write_png(out / "confusion.png", metrics.confusion_image(
        np.array(test["confusion"]), f"test: accuracy {100 * test['accuracy']:.1f}%, "
        f"macro-F1 {100 * test['macro_f1']:.1f}%"))
  return {"test": test, f"best_val_{SELECT_BY[config.target]}": best_score, "epochs": len(history),
          "history": history}


def fit_dagger_round(data_path, run_dir, previous_run, config) -> dict:
  """A DAgger round's training (tello_mj.pipeline.dagger.Learner.fit) with the DaggerConfig's own
  TrainConfig, from the previous round's weights when there is one (round 0: the config's `init`
  model's, if any). A stopped run's checkpoint in run_dir is resumed, a damaged one dropped."""
  resume, resumed_s = pathlib.Path(run_dir) / "checkpoint.npz", 0.0
  if resume.exists():
    try:
      resumed_s = sum(e["seconds"] for e in ckpt.load_resume(resume)[1]["history"])
    except ckpt.CheckpointError:
      resume.unlink()  # the round's training starts over
  init = None if previous_run is None else ckpt.load_model(previous_run)[0]
  return {**fit(config.train, data_path, run_dir, resume=resume.exists(), init=init), "resumed_s": resumed_s}


def dagger_learner():
  """train_jax as DAgger's learner: this training, and trained models as flight policies."""
  from tello_mj.pipeline.dagger import Learner  # (here, not at the top: they load MuJoCo, which training needs not)
  from train_jax.policy import ModelPolicy
  return Learner(fit=fit_dagger_round, load=ModelPolicy)
