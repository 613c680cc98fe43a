"""Compiled code is dropped before the process runs out of memory maps (train_jax.compiled)."""

import importlib.metadata
import os
import subprocess
import sys

import jax
import jax.numpy as jnp

from train_jax import compiled, xla_flags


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


def test_compiled_code_kept_on_disk_is_loaded_again_with_the_same_results(tmp_path):
  from jax.experimental.compilation_cache import compilation_cache
  saved = {k: getattr(jax.config, k) for k in ("jax_compilation_cache_dir",
                                                "jax_persistent_cache_min_compile_time_secs")}
  hits = []

  def listen(event, **kwargs):
    hits.append(event)

  jax.config.update("jax_compilation_cache_dir", None)
  compilation_cache.reset_cache()
  jax.monitoring.register_event_listener(listen)
  try:
    directory = tmp_path / "compiled"
    assert compiled.use_disk_cache(directory) == directory and directory.is_dir()
    assert compiled.use_disk_cache(tmp_path / "other") == directory  # a directory chosen is kept
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)  # (this function compiles in ms)

    @jax.jit
    def f(x):
      return jnp.tanh(x @ x.T) * 3.0

    x = jnp.linspace(-1.0, 1.0, 64).reshape(8, 8)
    want = f(x)
    assert len(list(directory.glob("jit_f-*-cache"))) == 1 and "/jax/compilation_cache/cache_hits" not in hits
    jax.clear_caches()
    hits.clear()
    got = f(x)
    assert hits.count("/jax/compilation_cache/cache_hits") == 1  # loaded, not compiled
    assert jnp.array_equal(got, want) and float(jnp.abs(want).max()) > 0.5
  finally:
    jax.monitoring.unregister_event_listener(listen)
    for k, v in saved.items():
      jax.config.update(k, v)
    compilation_cache.reset_cache()


def test_the_cache_directory_comes_from_the_environment(tmp_path):
  assert compiled.cache_dir({compiled.CACHE_ENV: "off"}) is None
  assert compiled.cache_dir({compiled.CACHE_ENV: "OFF"}) is None
  assert compiled.cache_dir({compiled.CACHE_ENV: str(tmp_path)}) == tmp_path
  assert compiled.cache_dir({"XDG_CACHE_HOME": str(tmp_path)}) == tmp_path / "tello-mj" / "jax"
  assert compiled.cache_dir({}).parts[-3:] == (".cache", "tello-mj", "jax")


def test_a_full_cache_drops_its_oldest_entries_down_to_half_and_nothing_else(tmp_path):
  import os
  names = [f"jit_step{i}-{i:064x}-cache" for i in range(10)]
  for i, name in enumerate(names):  # 10 entries of 100 bytes, entry 0 the oldest
    (tmp_path / name).write_bytes(bytes(100))
    os.utime(tmp_path / name, (1000 + i, 1000 + i))
  theirs = ["archive.tar", "notes-cache", f"old-{0:064x}-cache.bak"]  # a user's files in the same folder
  for name in theirs:
    (tmp_path / name).write_bytes(bytes(5000))
    os.utime(tmp_path / name, (10, 10))  # older than every entry
  assert compiled.prune(tmp_path, most=1000) == 0  # at the limit: nothing goes (their files do not count)
  assert compiled.prune(tmp_path, most=900) == 6  # down to 450 bytes: the 6 oldest entries go
  assert sorted(p.name for p in tmp_path.iterdir()) == sorted(theirs + names[6:])


def test_training_sets_its_xla_flag_for_the_jaxlib_it_was_measured_on_and_never_over_the_users():
  assert xla_flags.with_defaults("", "0.10.2") == xla_flags.FLAG
  assert xla_flags.with_defaults("--xla_backend_optimization_level=1", "0.10.0") == (
      f"--xla_backend_optimization_level=1 {xla_flags.FLAG}")
  for flags, version in (("", "0.7.2"), ("", "0.11.0"), ("", None),
                         ("--xla_cpu_use_fusion_emitters=true", "0.10.2")):  # unknown to it, or the user's
    assert xla_flags.with_defaults(flags, version) == flags
  env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
  code = "import os, train_jax, jax; jax.numpy.ones(2).block_until_ready(); print(os.environ.get('XLA_FLAGS'))"
  done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120, check=True)
  assert done.stdout.strip() == (xla_flags.with_defaults("", importlib.metadata.version("jaxlib")) or "None")
