"""Compiled code is dropped before the process runs out of memory maps (train_jax.compiled)."""

import jax
import jax.numpy as jnp

from train_jax import compiled


def test_compiled_code_is_dropped_only_near_the_map_limit(tmp_path):
  @jax.jit
  def double(x):
    return 2 * x

  for n in (1, 2, 3):  # three shapes: three compiled versions
    double(jnp.ones(n))
  assert double._cache_size() == 3
  held = compiled.map_count()
  assert held > 100  # this process's maps: libraries, heaps and compiled code
  limit = tmp_path / "max_map_count"
  limit.write_text(f"{4 * held}\n")
  assert not compiled.free_if_near_limit(limit=str(limit)) and double._cache_size() == 3
  limit.write_text(f"{held + 10}\n")  # past half of it
  assert compiled.free_if_near_limit(limit=str(limit)) and double._cache_size() == 0
  assert float(double(jnp.ones(2))[1]) == 2.0  # compiled again when needed
  assert not compiled.free_if_near_limit(limit=str(tmp_path / "absent"))  # not Linux: nothing to do
