"""A pilot with memory: the thesis CNN's encoder per step, a hand-written GRU across the flight's
steps, a dense layer to the 5 logits. Pure functions over a plain pytree of parameters.

Per step t of a flight: the image's four conv + pool blocks (model.py), flattened and joined with the
sensors (3) and the one-hot previous two commands (10), are the GRU's input x_t;

    z = sigmoid(x W_z + h U_z + b_z)          (update gate)
    r = sigmoid(x W_r + h U_r + b_r)          (reset gate)
    n = tanh(x W_n + (r * h) U_n + b_n)       (candidate)
    h' = (1 - z) * n + z * h

from h_0 = 0 at the flight's start; logits_t = h_t W_o + b_o. Batches are flights padded to one
length with a mask: a masked step leaves h as it was, and its logits are not used.
Its frames may first pass a fixed filter (`input_norm`, train_jax.contrast), applied by whoever
feeds these functions (training's batches, the policy), never inside them.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from tello_mj.actions import N_ACTIONS
from train_jax import contrast, model

GATES = ("z", "r", "n")


@dataclasses.dataclass(frozen=True)
class RecurrentArchitecture:
  height: int = 120
  width: int = 160
  filters: tuple = (8, 16, 8, 32)
  kernels: tuple = (3, 3, 5, 7)
  hidden: int = 64
  n_sensors: int = 3
  n_prev: int = 2  # previous commands in the input: 2 (as the thesis network) or 0 (memory only)
  input_norm: str = "none"  # the fixed filter its frames pass first (train_jax.contrast.NORMS)

  def __post_init__(self):
    if self.n_prev not in (0, 2):
      raise ValueError(f"n_prev must be 0 or 2, got {self.n_prev}")
    model.check_filters(self.filters, self.kernels)
    contrast.check(self.input_norm)

  def encoder(self) -> model.Architecture:
    return model.Architecture(height=self.height, width=self.width, filters=self.filters,
                              kernels=self.kernels, n_sensors=self.n_sensors)

  def n_inputs(self) -> int:
    h, w, c = self.encoder().feature_shape()
    return h * w * c + self.n_sensors + self.n_prev * N_ACTIONS

  def to_dict(self) -> dict:
    d = dataclasses.asdict(self)
    if d["input_norm"] == "none":  # as model.json files written before the option
      del d["input_norm"]
    return d


def init(key: jax.Array, arch: RecurrentArchitecture = RecurrentArchitecture()) -> dict:
  """Glorot-uniform input and output kernels, orthogonal recurrent kernels, zero biases.

  Returns {"conv": [(w, b), ...], "gru": {"W_z", "U_z", "b_z", ...}, "out": [(w (hidden, 5), b)]}.
  """
  k_conv, k_gru, k_out = jax.random.split(key, 3)
  conv = model.init(k_conv, arch.encoder())["conv"]
  n_in, n_h = arch.n_inputs(), arch.hidden
  keys = jax.random.split(k_gru, 2 * len(GATES))
  gru = {}
  for i, g in enumerate(GATES):
    gru[f"W_{g}"] = model._glorot(keys[2 * i], (n_in, n_h), n_in, n_h)
    gru[f"U_{g}"] = jax.nn.initializers.orthogonal()(keys[2 * i + 1], (n_h, n_h), jnp.float32)
    gru[f"b_{g}"] = jnp.zeros(n_h, jnp.float32)
  out = [(model._glorot(k_out, (n_h, N_ACTIONS), n_h, N_ACTIONS), jnp.zeros(N_ACTIONS, jnp.float32))]
  return {"conv": conv, "gru": gru, "out": out}


def encode(params: dict, images: jax.Array, sensors: jax.Array, prev_commands: jax.Array) -> jax.Array:
  """(N, n_inputs) GRU inputs of N steps: images (N, H, W), sensors (N, 3), prev_commands (N, 2)
  (of which the network takes as many as its GRU's input has room for: 2, or 0)."""
  x = images.astype(jnp.float32)
  if images.dtype == jnp.uint8:
    x = x / 255.0
  x = x[..., None]
  for w, b in params["conv"]:
    x = model.block(x, w, b)
  x = x.reshape(x.shape[0], -1)
  n_prev = (params["gru"]["W_z"].shape[0] - x.shape[1] - sensors.shape[1]) // N_ACTIONS
  return jnp.concatenate([x, sensors.astype(jnp.float32), model.one_hot_prev(prev_commands[:, :n_prev])], axis=1)


def gru_cell(gru: dict, h: jax.Array, x: jax.Array) -> jax.Array:
  """One GRU step: (B, hidden) state, (B, n_inputs) input -> (B, hidden) next state."""
  z = jax.nn.sigmoid(x @ gru["W_z"] + h @ gru["U_z"] + gru["b_z"])
  r = jax.nn.sigmoid(x @ gru["W_r"] + h @ gru["U_r"] + gru["b_r"])
  n = jnp.tanh(x @ gru["W_n"] + (r * h) @ gru["U_n"] + gru["b_n"])
  return (1.0 - z) * n + z * h


def initial_state(params: dict, batch: int) -> jax.Array:
  return jnp.zeros((batch, params["gru"]["U_z"].shape[0]), jnp.float32)


def apply(params: dict, images: jax.Array, sensors: jax.Array, prev_commands: jax.Array,
          mask: jax.Array) -> jax.Array:
  """Logits (B, T, 5) of B flights padded to T steps.

  Args:
    images: (B, T, H, W) float in [0, 1] or uint8.
    sensors: (B, T, 3).
    prev_commands: (B, T, 2) int, -1 for none.
    mask: (B, T) bool, True on a flight's real steps (a prefix of each row).
  """
  b, t = mask.shape
  x = encode(params, images.reshape(b * t, *images.shape[2:]), sensors.reshape(b * t, -1),
             prev_commands.reshape(b * t, -1)).reshape(b, t, -1)
  return _through_gru(params, x, mask)


def apply_packed(params: dict, images: jax.Array, sensors: jax.Array, prev_commands: jax.Array,
                 where: jax.Array, mask: jax.Array) -> jax.Array:
  """`apply` with the encoder run on the real steps only: images (N, H, W), sensors (N, 3) and
  prev_commands (N, 2) of N packed steps, `where` (N,) their flat index b * T + t in the (B, T)
  batch (B * T for a packing row, dropped). Logits (B, T, 5); padded steps get the encoding of a
  zero input, which their mask ignores."""
  b, t = mask.shape
  x = encode(params, images, sensors, prev_commands)
  grid = jnp.zeros((b * t + 1, x.shape[1]), x.dtype).at[where].set(x)[:-1]
  return _through_gru(params, grid.reshape(b, t, -1), mask)


def _through_gru(params: dict, x: jax.Array, mask: jax.Array) -> jax.Array:
  """Logits (B, T, 5) of the GRU run over inputs x (B, T, n_inputs) from h = 0; a masked step
  keeps h."""
  gru = params["gru"]

  def scan_step(h, inputs):
    x_t, m_t = inputs
    h = jnp.where(m_t[:, None], gru_cell(gru, h, x_t), h)
    return h, h

  _, hs = jax.lax.scan(scan_step, initial_state(params, mask.shape[0]),
                       (jnp.swapaxes(x, 0, 1), jnp.swapaxes(mask, 0, 1)))
  w, bias = params["out"][0]
  return jnp.swapaxes(hs, 0, 1) @ w + bias


def step(params: dict, h: jax.Array, images: jax.Array, sensors: jax.Array,
         prev_commands: jax.Array) -> tuple[jax.Array, jax.Array]:
  """One command for B flights at once: (logits (B, 5), next state (B, hidden)) from state h
  (B, hidden) and one observation each (images (B, H, W), sensors (B, 3), prev_commands (B, 2))."""
  h = gru_cell(params["gru"], h, encode(params, images, sensors, prev_commands))
  w, bias = params["out"][0]
  return h @ w + bias, h


def count_params(params) -> int:
  return int(sum(np.prod(leaf.shape) for leaf in jax.tree_util.tree_leaves(params)))
