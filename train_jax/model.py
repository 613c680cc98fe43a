"""The thesis CNN as a pure function over a plain pytree of parameters.

Input (B, H, W) grey in [0, 1] (default 120 x 160); four blocks of valid convolution (stride 1, ReLU)
and 2x2 max-pooling (stride 2) with filters (8, 16, 8, 32) and kernels (3, 3, 5, 7); the flattened
features (3 x 5 x 32 = 480 at 120 x 160) are joined with the sensors (3) and the one-hot previous
two commands (2 x 5); then dense 32 ReLU, dense 32 ReLU, dense 5 (logits). 34,061 parameters.
"""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

N_ACTIONS = 5


@dataclasses.dataclass(frozen=True)
class Architecture:
  height: int = 120
  width: int = 160
  filters: tuple = (8, 16, 8, 32)
  kernels: tuple = (3, 3, 5, 7)
  dense: tuple = (32, 32)
  n_sensors: int = 3
  n_prev: int = 2

  def feature_shape(self) -> tuple[int, int, int]:
    """(h, w, c) after the four conv + pool blocks."""
    h, w = self.height, self.width
    for k in self.kernels:
      h, w = (h - k + 1) // 2, (w - k + 1) // 2
      if h < 1 or w < 1:
        raise ValueError(f"{self.height}x{self.width} images are too small for kernels {self.kernels}")
    return h, w, self.filters[-1]

  def to_dict(self) -> dict:
    return dataclasses.asdict(self)


def _glorot(key, shape, fan_in, fan_out):
  limit = math.sqrt(6.0 / (fan_in + fan_out))
  return jax.random.uniform(key, shape, jnp.float32, -limit, limit)


def init(key: jax.Array, arch: Architecture = Architecture()) -> dict:
  """Glorot-uniform kernels (fans as Keras counts them), zero biases.

  Returns {"conv": [(w (k, k, c_in, c_out), b), ...], "dense": [(w (n_in, n_out), b), ...]}.
  """
  keys = jax.random.split(key, len(arch.kernels) + len(arch.dense) + 1)
  conv, c_in = [], 1
  for i, (k, c_out) in enumerate(zip(arch.kernels, arch.filters)):
    w = _glorot(keys[i], (k, k, c_in, c_out), k * k * c_in, k * k * c_out)
    conv.append((w, jnp.zeros(c_out, jnp.float32)))
    c_in = c_out
  h, w_, c = arch.feature_shape()
  n_in = h * w_ * c + arch.n_sensors + arch.n_prev * N_ACTIONS
  dense = []
  for i, n_out in enumerate((*arch.dense, N_ACTIONS)):
    dense.append((_glorot(keys[len(arch.kernels) + i], (n_in, n_out), n_in, n_out),
                  jnp.zeros(n_out, jnp.float32)))
    n_in = n_out
  return {"conv": conv, "dense": dense}


def count_params(params) -> int:
  return int(sum(np.prod(leaf.shape) for leaf in jax.tree_util.tree_leaves(params)))


def _max_pool(x: jax.Array) -> jax.Array:
  """2x2 max-pool, stride 2, dropping an odd last row/column (as Keras "valid" pooling).

  The maximum of four strided slices: measured fastest for a whole training step on this CPU
  (~290 samples/s against ~250 for a reshape and a max, ~190 for lax.reduce_window).
  """
  _, h, w, _ = x.shape
  x = x[:, : h // 2 * 2, : w // 2 * 2]
  return jnp.maximum(jnp.maximum(x[:, 0::2, 0::2], x[:, 1::2, 0::2]),
                     jnp.maximum(x[:, 0::2, 1::2], x[:, 1::2, 1::2]))


def one_hot_prev(prev_commands: jax.Array) -> jax.Array:
  """(B, 2) int commands (-1 none) -> (B, 10) one-hot, zeros for none."""
  return jax.nn.one_hot(prev_commands, N_ACTIONS).reshape(prev_commands.shape[0], -1)


def apply(params: dict, images: jax.Array, sensors: jax.Array, prev_commands: jax.Array,
          dtype=jnp.float32) -> jax.Array:
  """Logits (B, 5).

  Args:
    images: (B, H, W) float in [0, 1] (or uint8, divided by 255 here).
    sensors: (B, 3) height m, distance m, command count.
    prev_commands: (B, 2) int, -1 for none.
    dtype: compute dtype (bfloat16 on accelerators); parameters stay float32.
  """
  x = images.astype(dtype)
  if images.dtype == jnp.uint8:
    x = x / 255.0
  x = x[..., None]
  for w, b in params["conv"]:
    x = jax.lax.conv_general_dilated(x, w.astype(dtype), (1, 1), "VALID",
                                     dimension_numbers=("NHWC", "HWIO", "NHWC"))
    x = _max_pool(jax.nn.relu(x + b.astype(dtype)))
  x = x.reshape(x.shape[0], -1)
  x = jnp.concatenate([x, sensors.astype(dtype), one_hot_prev(prev_commands).astype(dtype)], axis=1)
  dense = params["dense"]
  for w, b in dense[:-1]:
    x = jax.nn.relu(x @ w.astype(dtype) + b.astype(dtype))
  w, b = dense[-1]
  return (x @ w.astype(dtype) + b.astype(dtype)).astype(jnp.float32)
