"""The thesis CNN as a pure function over a plain pytree of parameters.

Input (B, H, W) grey in [0, 1] (default 120 x 160); four blocks of valid convolution (stride 1, ReLU)
and 2x2 max-pooling (stride 2) with filters (8, 16, 8, 32) and kernels (3, 3, 5, 7); the flattened
features (3 x 5 x 32 = 480 at 120 x 160) are joined with the sensors (3) and the one-hot previous
two commands (2 x 5); then dense 32 ReLU, dense 32 ReLU, dense 5 (logits). 34,061 parameters.
"""

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from tello_mj.actions import N_ACTIONS
from train_jax.config import FILTERS, KERNELS, check_filters  # noqa: F401 (API)


@dataclasses.dataclass(frozen=True)
class Architecture:
  height: int = 120
  width: int = 160
  filters: tuple = FILTERS
  kernels: tuple = KERNELS
  dense: tuple = (32, 32)
  n_sensors: int = 3
  n_prev: int = 2  # previous commands in the input (the thesis: 2; `--arch history`: more)
  frames: int = 1  # images stacked as input channels, the newest first (`--arch history`)

  def __post_init__(self):
    if self.n_prev < 2 or self.frames < 1:
      raise ValueError(f"n_prev must be at least 2 and frames at least 1, got {self.n_prev}, {self.frames}")
    check_filters(self.filters, self.kernels)

  @classmethod
  def from_dict(cls, d: dict) -> "Architecture":
    """The architecture a model.json stores (tuples as lists; `frames` absent before it existed)."""
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})

  def feature_shape(self) -> tuple[int, int, int]:
    """(h, w, c) after the four conv + pool blocks."""
    h, w = self.height, self.width
    for k in self.kernels:
      h, w = (h - k + 1) // 2, (w - k + 1) // 2
      if h < 1 or w < 1:
        raise ValueError(f"{self.height}x{self.width} images are too small for kernels {self.kernels}")
    return h, w, self.filters[-1]

  def to_dict(self) -> dict:
    d = dataclasses.asdict(self)
    if d["frames"] == 1:  # as model.json files written before stacked frames existed
      del d["frames"]
    return d


def _glorot(key, shape, fan_in, fan_out):
  limit = math.sqrt(6.0 / (fan_in + fan_out))
  return jax.random.uniform(key, shape, jnp.float32, -limit, limit)


def init(key: jax.Array, arch: Architecture = Architecture()) -> dict:
  """Glorot-uniform kernels (fans as Keras counts them), zero biases.

  Returns {"conv": [(w (k, k, c_in, c_out), b), ...], "dense": [(w (n_in, n_out), b), ...]}.
  """
  keys = jax.random.split(key, len(arch.kernels) + len(arch.dense) + 1)
  conv, c_in = [], arch.frames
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


# Samples per weight-gradient convolution. XLA's CPU backend computes a weight gradient as one
# convolution whose window is the whole output image; at 32 samples it runs 3-7x slower than the
# sum of the same convolution over chunks of 8 (docs/decisions.md, "Training speed").
GRAD_CHUNK = 8


def _xla_conv(x: jax.Array, w: jax.Array) -> jax.Array:
  return jax.lax.conv_general_dilated(x, w, (1, 1), "VALID", dimension_numbers=("NHWC", "HWIO", "NHWC"))


def _shifted_sum(tap, w: jax.Array) -> jax.Array:
  """sum over the k x k taps of tap(dy, dx) * w[dy, dx, 0], row-major from (0, 0): the one order
  both one-channel convolutions add in, so their values agree bit for bit."""
  k = w.shape[0]
  out = tap(0, 0) * w[0, 0, 0]
  for dy in range(k):
    for dx in range(k):
      if dy or dx:
        out = out + tap(dy, dx) * w[dy, dx, 0]
  return out


def _shifted_sum_conv(x: jax.Array, w: jax.Array) -> jax.Array:
  """A convolution of one input channel as k * k shifted multiply-adds: one fused loop, ~8x faster
  on the CPU than a convolution over a single channel."""
  k = w.shape[0]
  h, wd = x.shape[1] - k + 1, x.shape[2] - k + 1
  return _shifted_sum(lambda dy, dx: x[:, dy:dy + h, dx:dx + wd], w)


@jax.custom_vjp
def conv(x: jax.Array, w: jax.Array) -> jax.Array:
  """Valid convolution, stride 1, NHWC x HWIO -> NHWC; the weight gradient is summed over chunks of
  GRAD_CHUNK samples."""
  return _shifted_sum_conv(x, w) if x.shape[-1] == 1 else _xla_conv(x, w)


def _conv_fwd(x, w):
  return conv(x, w), (x, w)


def _conv_bwd(residuals, g):
  x, w = residuals
  dx = jax.vjp(lambda x_: _xla_conv(x_, w), x)[1](g)[0]  # removed by XLA where x is the input image
  dw = jnp.zeros_like(w)
  for i in range(0, x.shape[0], GRAD_CHUNK):
    x_i, g_i = x[i:i + GRAD_CHUNK], g[i:i + GRAD_CHUNK]
    dw = dw + jax.vjp(lambda w_: _xla_conv(x_i, w_), w)[1](g_i)[0]
  return dx, dw


conv.defvjp(_conv_fwd, _conv_bwd)


CORNERS = ((0, 0), (0, 1), (1, 0), (1, 1))  # a 2x2 pooling window's corners, row-major (_quarters' order)


def _quarters(x: jax.Array) -> tuple:
  """The four corners of every 2x2 window in row-major order (an odd last row/column dropped)."""
  _, h, w, _ = x.shape
  x = x[:, : h // 2 * 2, : w // 2 * 2]
  return x[:, 0::2, 0::2], x[:, 0::2, 1::2], x[:, 1::2, 0::2], x[:, 1::2, 1::2]


def _window_max(q) -> jax.Array:
  """The maximum of the four corners' values q."""
  return jnp.maximum(jnp.maximum(q[0], q[1]), jnp.maximum(q[2], q[3]))


def _first_max(q) -> tuple:
  """(the maximum of the four corners' values q, int8 index of the first corner that holds it)."""
  best, corner = q[0], jnp.zeros(q[0].shape, jnp.int8)
  for i in (1, 2, 3):
    wins = q[i] > best  # strict: a tie stays with the earlier corner
    best, corner = jnp.where(wins, q[i], best), jnp.where(wins, jnp.int8(i), corner)
  return best, corner


def max_pool(x: jax.Array) -> jax.Array:
  """2x2 max-pool, stride 2, dropping an odd last row/column (as Keras "valid" pooling).

  The gradient goes to the first maximum of each window in row-major order, as in Keras; written
  out (the forward pass keeps which corner won) it costs less than differentiating three maximums.
  """
  return _max_pool(x, x.shape)


@functools.partial(jax.custom_vjp, nondiff_argnums=(1,))
def _max_pool(x: jax.Array, shape: tuple) -> jax.Array:
  return _window_max(_quarters(x))


def _max_pool_fwd(x, shape):
  return _first_max(_quarters(x))


def _max_pool_bwd(shape, corner, g):
  """Each window's gradient to its winning corner, the four corners interleaved back by padding."""
  _, h, w, _ = shape
  zero = jnp.zeros((), g.dtype)
  dx = jnp.zeros(shape, g.dtype)
  for i, (r, c) in enumerate(CORNERS):
    part = jnp.where(corner == i, g, zero)
    h2, w2 = part.shape[1], part.shape[2]
    dx = dx + jax.lax.pad(part, zero, [(0, 0, 0), (r, h - 2 * h2 + 1 - r, 1),
                                       (c, w - 2 * w2 + 1 - c, 1), (0, 0, 0)])
  return (dx,)


_max_pool.defvjp(_max_pool_fwd, _max_pool_bwd)


def block(x: jax.Array, w: jax.Array, b: jax.Array) -> jax.Array:
  """One conv block: max_pool(relu(conv(x, w) + b)). A block of one input channel (the first, of a
  grey image) is `_image_block`: the same values, bit for bit, and its weight gradient one matrix
  product."""
  if x.shape[-1] == 1:
    return _image_block(x, w, b)
  return max_pool(jax.nn.relu(conv(x, w) + b))


def _pooled_size(x: jax.Array, k: int) -> tuple[int, int]:
  """(h2, w2): the pooled grid of a valid k x k convolution of x (B, H, W, C)."""
  return (x.shape[1] - k + 1) // 2, (x.shape[2] - k + 1) // 2


def _strided(image: jax.Array, dy: int, dx: int, h2: int, w2: int) -> jax.Array:
  """(B, h2, w2) pixels image[:, dy + 2i, dx + 2j] of a (B, H, W) image."""
  return image[:, dy:dy + 2 * h2 - 1:2, dx:dx + 2 * w2 - 1:2]


def _corner_values(x, w, b) -> list:
  """relu(conv(x, w) + b) at each pooling window's CORNERS, (B, h2, w2, C) each: the shifted sums of
  `_shifted_sum_conv` in its order on the pooled grid, so the full-resolution activation (4x the
  pooled one) is never stored."""
  h2, w2 = _pooled_size(x, w.shape[0])
  image = x[..., 0]
  return [jax.nn.relu(_shifted_sum(lambda dy, dx: _strided(image, r + dy, s + dx, h2, w2)[..., None], w) + b)
          for r, s in CORNERS]


@jax.custom_vjp
def _image_block(x: jax.Array, w: jax.Array, b: jax.Array) -> jax.Array:
  return _window_max(_corner_values(x, w, b))


def _views(x: jax.Array, k: int) -> jax.Array:
  """(B h2 w2, (k + 1)^2) pixels of the strided views every corner and tap of a k x k block reads:
  column a (k + 1) + e holds x[:, a + 2i, e + 2j]."""
  h2, w2 = _pooled_size(x, k)
  return jnp.stack([_strided(x[..., 0], a, e, h2, w2).reshape(-1) for a in range(k + 1) for e in range(k + 1)], -1)


def _image_block_fwd(x, w, b):
  """The conv at the four corners as one matrix product, views (N, (k + 1)^2) x kernels
  ((k + 1)^2, 4 C): each corner's kernel is w placed at its offset in a (k + 1) x (k + 1) window.
  (Training's forward pass: its sums run in another order than the shifted sums, so its values
  equal the flying network's to float rounding.)"""
  k, c = w.shape[0], w.shape[-1]
  h2, w2 = _pooled_size(x, k)
  views = _views(x, k)
  kernels = jnp.stack([jnp.pad(w[:, :, 0], ((r, 1 - r), (s, 1 - s), (0, 0))) for r, s in CORNERS], axis=2)
  values = jax.nn.relu((views @ kernels.reshape(-1, 4 * c)).reshape(x.shape[0], h2, w2, 4, c) + b)
  best, corner = _first_max([values[..., i, :] for i in range(4)])  # (as max_pool)
  return best, (x, w, views, corner, best)


def _image_block_bwd(residuals, g):
  """The gradient reaches each window's winning corner where its value is positive (relu); the
  weight gradient is the forward's product transposed: views^T x the four corners' gradients."""
  x, w, views, corner, best = residuals
  k, c = w.shape[0], w.shape[-1]
  zero = jnp.zeros((), g.dtype)
  g = jnp.where(best > 0, g, zero)
  by_corner = jnp.stack([jnp.where(corner == i, g, zero) for i in range(4)], axis=-2)
  products = (views.T @ by_corner.reshape(-1, 4 * c)).reshape(k + 1, k + 1, 4, c)
  dw = sum(products[r:r + k, s:s + k, i] for i, (r, s) in enumerate(CORNERS))
  full = (x.shape[0], x.shape[1] - k + 1, x.shape[2] - k + 1, c)  # the conv's output, for the input's gradient
  dx = jax.vjp(lambda x_: _xla_conv(x_, w), x)[1](_max_pool_bwd(full, corner, g)[0])[0]  # (dropped for images)
  return dx, dw[:, :, None, :].astype(w.dtype), g.sum((0, 1, 2))


_image_block.defvjp(_image_block_fwd, _image_block_bwd)


def one_hot_prev(prev_commands: jax.Array) -> jax.Array:
  """(B, K) int commands (-1 none) -> (B, 5 K) one-hot, zeros for none (as tello_mj.actions.one_hot)."""
  return jax.nn.one_hot(prev_commands, N_ACTIONS).reshape(prev_commands.shape[0], -1)


def apply(params: dict, images: jax.Array, sensors: jax.Array, prev_commands: jax.Array,
          dtype=jnp.float32) -> jax.Array:
  """Logits (B, 5).

  Args:
    images: (B, H, W) float in [0, 1] (or uint8, divided by 255 here); (B, F, H, W) for a network
      whose first convolution takes F stacked frames.
    sensors: (B, 3) height m, distance m, command count.
    prev_commands: (B, K) int, the last command first, -1 for none (K = 2 for the thesis network).
    dtype: compute dtype (bfloat16 on accelerators); parameters stay float32.
  """
  return _network(params, images, sensors, prev_commands, dtype, block)


def _reference_pool(x: jax.Array) -> jax.Array:
  _, h, w, _ = x.shape
  return jax.lax.reduce_window(x[:, : h // 2 * 2, : w // 2 * 2], -jnp.inf, jax.lax.max,
                               (1, 2, 2, 1), (1, 2, 2, 1), "VALID")


def apply_reference(params: dict, images: jax.Array, sensors: jax.Array, prev_commands: jax.Array,
                    dtype=jnp.float32) -> jax.Array:
  """The same network with XLA's convolution, `reduce_window` pooling and automatic differentiation
  throughout: the plain formulation `apply` is tested and benchmarked against. Values and gradients
  agree to float rounding, ties included (`reduce_window`'s gradient also takes the first maximum)."""
  return _network(params, images, sensors, prev_commands, dtype, _reference_block)


def _reference_block(x, w, b):
  return _reference_pool(jax.nn.relu(_xla_conv(x, w) + b))


def _network(params, images, sensors, prev_commands, dtype, block_fn):
  x = images.astype(dtype)
  if images.dtype == jnp.uint8:
    x = x / 255.0
  x = x[..., None] if x.ndim == 3 else jnp.moveaxis(x, 1, -1)  # frames as channels
  for w, b in params["conv"]:
    x = block_fn(x, w.astype(dtype), b.astype(dtype))
  x = x.reshape(x.shape[0], -1)
  x = jnp.concatenate([x, sensors.astype(dtype), one_hot_prev(prev_commands).astype(dtype)], axis=1)
  dense = params["dense"]
  for w, b in dense[:-1]:
    x = jax.nn.relu(x @ w.astype(dtype) + b.astype(dtype))
  w, b = dense[-1]
  return (x @ w.astype(dtype) + b.astype(dtype)).astype(jnp.float32)
