"""Adam, hand-rolled as a pair of pure functions over pytrees (jax.example_libraries style)."""

from typing import NamedTuple

import jax
import jax.numpy as jnp


class AdamState(NamedTuple):
  params: object
  m: object  # first moments, same tree as params
  v: object  # second moments
  step: jax.Array  # updates done so far (int32 scalar)


def init(params) -> AdamState:
  zeros = jax.tree_util.tree_map(jnp.zeros_like, params)
  return AdamState(params, zeros, zeros, jnp.zeros((), jnp.int32))


def update(grads, state: AdamState, lr: float = 1e-3, b1: float = 0.9, b2: float = 0.999,
           eps: float = 1e-7) -> AdamState:
  """One Adam step with bias correction: p -= lr * m_hat / (sqrt(v_hat) + eps).

  Raises TypeError when `grads` and the parameters are not the same tree.
  """
  if jax.tree_util.tree_structure(grads) != jax.tree_util.tree_structure(state.params):
    raise TypeError("gradient tree does not match the parameter tree: "
                    f"{jax.tree_util.tree_structure(grads)} vs {jax.tree_util.tree_structure(state.params)}")
  step = state.step + 1
  t = step.astype(jnp.float32)
  m = jax.tree_util.tree_map(lambda m, g: b1 * m + (1 - b1) * g, state.m, grads)
  v = jax.tree_util.tree_map(lambda v, g: b2 * v + (1 - b2) * g * g, state.v, grads)
  c1, c2 = 1 - b1**t, 1 - b2**t
  params = jax.tree_util.tree_map(lambda p, m, v: p - lr * (m / c1) / (jnp.sqrt(v / c2) + eps),
                                  state.params, m, v)
  return AdamState(params, m, v, step)
