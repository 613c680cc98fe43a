"""Files of a training run: model.npz + model.json (the trained model), checkpoint.npz (resume); and
whether a trained model's weights fit a network that is to start from them (`check_init`), or
do once widened to its wider encoder (`widen`)."""

import json
import pathlib
import zipfile
import zlib

import jax
import jax.numpy as jnp
import numpy as np

from tello_mj.pipeline import files

MODEL_VERSION = 1
RESUME_VERSION = 2  # 2: the whole TrainConfig in its identity, the best score as best_score


# What a damaged .npz or .json raises: a truncated zip, a bad CRC, a missing member, bad JSON.
DAMAGED = (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile, zlib.error, UnicodeDecodeError)


def _first_line(error: BaseException) -> str:
  return (str(error).splitlines() or [type(error).__name__])[0]


class CheckpointError(ValueError):
  """A model directory or checkpoint that cannot be used here (missing, other version or model)."""


LAYER_GROUPS = ("conv", "dense", "out")  # lists of (kernel, bias); "gru" (recurrent.py) is a dict


def flatten(params: dict, prefix: str = "") -> dict:
  """{"conv0_w": ..., "conv0_b": ..., "dense2_b": ..., "gru_U_z": ...} as numpy arrays."""
  out = {}
  for group in LAYER_GROUPS:
    for i, (w, b) in enumerate(params.get(group, ())):
      out[f"{prefix}{group}{i}_w"], out[f"{prefix}{group}{i}_b"] = np.asarray(w), np.asarray(b)
  for name, value in params.get("gru", {}).items():
    out[f"{prefix}gru_{name}"] = np.asarray(value)
  return out


def unflatten(arrays, prefix: str = "") -> dict:
  params = {}
  for group in LAYER_GROUPS:
    layers, i = [], 0
    while f"{prefix}{group}{i}_w" in arrays:
      layers.append((jnp.asarray(arrays[f"{prefix}{group}{i}_w"]), jnp.asarray(arrays[f"{prefix}{group}{i}_b"])))
      i += 1
    if layers:
      params[group] = layers
  gru = {k[len(prefix) + 4:]: jnp.asarray(arrays[k]) for k in arrays if k.startswith(f"{prefix}gru_")}
  if gru:
    params["gru"] = gru
  return params


RETRAIN = "free space and train again (or --resume from the last checkpoint)"
RESUME = "the previous epoch's checkpoint is intact: free space and rerun with --resume"


def _atomic_savez(path: pathlib.Path, arrays: dict, then: str) -> None:
  files.atomic_write(path, lambda f: np.savez(f, **arrays), then)


def save_model(out: pathlib.Path, params: dict, card: dict) -> None:
  _atomic_savez(out / "model.npz", flatten(params), RETRAIN)
  files.write_json(out / "model.json", {"version": MODEL_VERSION, **card}, then=RETRAIN)


def load_model(directory: pathlib.Path) -> tuple[dict, dict]:
  """(params, card) of a trained model; CheckpointError when it is missing or of another version."""
  directory = pathlib.Path(directory)
  try:
    card = json.loads((directory / "model.json").read_text())
    with np.load(directory / "model.npz") as arrays:
      params = unflatten(arrays)
  except FileNotFoundError as e:
    raise CheckpointError(f"{directory} holds no trained model ({pathlib.Path(e.filename).name} "
                          "missing); train one with 'tello-mj train'") from None
  except DAMAGED as e:
    raise CheckpointError(f"{directory}: model files are damaged ({_first_line(e)}); train again") from None
  if not isinstance(card, dict) or not isinstance(card.get("camera", {}), dict) or not isinstance(
      card.get("architecture", {}), dict):
    raise CheckpointError(f"{directory}/model.json is not a model card (an object with 'camera' and "
                          "'architecture' objects); train again")
  if card.get("version") != MODEL_VERSION:
    raise CheckpointError(f"{directory}: model version {card.get('version')!r}, this tello-mj reads "
                          f"version {MODEL_VERSION}; train it again")
  return params, card


def resume_arrays(state, best) -> dict:
  """What save_resume keeps of a training state (adam.AdamState) and its best weights, by prefix."""
  return {**flatten(state.params, "p_"), **flatten(state.m, "m_"), **flatten(state.v, "v_"),
          **flatten(best, "best_")}


def save_resume(path: pathlib.Path, arrays: dict, meta: dict) -> None:
  """Writes the resume checkpoint atomically: a kill leaves the previous epoch's one intact."""
  _atomic_savez(path, {**arrays, "meta": np.frombuffer(json.dumps(
      {"version": RESUME_VERSION, **meta}).encode(), np.uint8)}, RESUME)


def load_resume(path: pathlib.Path) -> tuple[dict, dict]:
  try:
    with np.load(path) as f:
      arrays = {k: f[k] for k in f.files}
    meta = json.loads(arrays.pop("meta").tobytes())
  except FileNotFoundError:
    raise CheckpointError(f"{path} does not exist: nothing to resume (drop --resume)") from None
  except DAMAGED as e:
    raise CheckpointError(f"{path} is damaged ({_first_line(e)}); start without --resume") from None
  if not isinstance(meta, dict) or meta.get("version") != RESUME_VERSION:
    version = meta.get("version") if isinstance(meta, dict) else None
    raise CheckpointError(f"{path}: checkpoint version {version!r} is not "
                          f"{RESUME_VERSION}; start without --resume")
  return arrays, meta


def check_init(init, fresh) -> None:
  """ValueError unless parameters `init` (a trained model's) have the shapes of the network being
  trained (`fresh`: its initial parameters), naming the first that differs."""
  have = {jax.tree_util.keystr(k): np.shape(v) for k, v in jax.tree_util.tree_leaves_with_path(init)}
  want = {jax.tree_util.keystr(k): np.shape(v) for k, v in jax.tree_util.tree_leaves_with_path(fresh)}
  for name in sorted(have.keys() | want.keys()):
    if have.get(name) != want.get(name):
      theirs = f"has no {name}" if name not in have else f"has {name} of shape {have[name]}"
      ours = "none" if name not in want else f"shape {want[name]}"
      raise ValueError(f"the model to start from is another network: it {theirs}, this training's {ours} (give "
                       "the same --arch, --hidden, --prev-commands and --filters as the model was trained with)")


def widen(init: dict, fresh: dict) -> dict | None:
  """`init` (a trained model's parameters) in the shapes of `fresh` (the initial parameters of the
  same network with as many or more filters in each convolution), computing the same function:
  each convolution keeps its kernels, its new filters take `fresh`'s kernels over every input, and
  the weights from a new channel into an old one (the next convolution's, or the first layer's
  after the encoder) are zero, so the new channels start silent and learn from the first step.
  None where `fresh` is another network (other layers, kernel sizes, fewer filters, other widths
  elsewhere); `check_init` then names the difference."""
  have, want = flatten(init), flatten(fresh)
  if have.keys() != want.keys():
    return None
  n_conv = sum(1 for k in want if k.startswith("conv") and k.endswith("_w"))
  old_c, new_c = have[f"conv{n_conv - 1}_w"].shape[-1], want[f"conv{n_conv - 1}_w"].shape[-1]
  out = {}
  for name, new in want.items():
    old = have[name]
    if old.shape == new.shape:
      out[name] = old
    elif old.ndim != new.ndim or any(a > b for a, b in zip(old.shape, new.shape)):
      return None
    elif name.startswith("conv") and old.ndim == 4 and old.shape[:2] == new.shape[:2]:
      c_in, c_out = old.shape[2:]
      out[name] = np.concatenate([np.pad(old, ((0, 0), (0, 0), (0, new.shape[2] - c_in), (0, 0))),
                                  new[..., c_out:]], axis=-1)
    elif name.startswith("conv") and old.ndim == 1:
      out[name] = np.concatenate([old, new[len(old):]])
    elif old.ndim == 2 and old.shape[1] == new.shape[1] and new_c > old_c and \
        (new.shape[0] - old.shape[0]) % (new_c - old_c) == 0:  # the encoder's flattened (h, w, c) features
      cells = (new.shape[0] - old.shape[0]) // (new_c - old_c)
      features = np.pad(old[:cells * old_c].reshape(cells, old_c, -1), ((0, 0), (0, new_c - old_c), (0, 0)))
      out[name] = np.concatenate([features.reshape(cells * new_c, -1), old[cells * old_c:]])
    else:
      return None
  return unflatten(out)


def starting_point(init: dict, fresh: dict) -> dict:
  """`init` as the parameters of the network `fresh` initialises: as they are, or widened to its
  wider encoder (`widen`); ValueError naming the difference where it is another network."""
  wide = widen(init, fresh)
  if wide is None:
    check_init(init, fresh)
  return wide
