"""Compiled code and the process's memory maps.

Every shape a jitted function meets is compiled code that stays mapped: XLA's CPU backend maps
three regions for each kernel, and the recurrent pilot's training step, compiled for each padded
batch shape (train_jax.sequences), takes some 800-2,700 maps a shape, more for longer flights. A
process past Linux's vm.max_map_count (65,530 by default) cannot map more: XLA's compiler fails
("Cannot allocate memory") and the process dies. `free_if_near_limit` drops JAX's compiled code
before that; what is needed again is compiled again, and results do not change.

Compiling a shape of that step takes seconds (a training run meets ~100 shapes), so training keeps
what took over a second to compile on disk (`use_disk_cache`, JAX's persistent compilation cache):
a later run, or the same run after its caches were dropped, loads it instead of compiling again.
The same code runs, so the numbers are the same bit for bit (docs/decisions.md).
"""

import os
import pathlib
import re

import jax

LIMIT = "/proc/sys/vm/max_map_count"
MAPS = "/proc/self/maps"
SHARE = 0.5  # of the limit: an epoch compiles ~25,000 maps' worth at most (docs/decisions.md)
CACHE_ENV = "TELLO_MJ_COMPILE_CACHE"  # a directory for compiled code, or "off"
CACHE_MIN_SECONDS = 1.0  # what compiles faster is not worth a file
CACHE_MAX_BYTES = 1 << 30  # past this, the oldest entries go (down to half of it) when a run starts
CACHE_ENTRY = re.compile(r"-[0-9a-f]{64}-(cache|atime)$")  # how JAX names its files: jit_NAME-SHA256-cache


def map_count(maps: str = MAPS) -> int:
  with open(maps, "rb") as f:
    return sum(1 for _ in f)


def free_if_near_limit(share: float = SHARE, limit: str = LIMIT, maps: str = MAPS) -> bool:
  """Clears JAX's caches of compiled code where this process holds more than `share` of the
  system's memory-map limit; True where it did. Where the counts cannot be read (not Linux), False."""
  try:
    with open(limit) as f:
      most = int(f.read())
    held = map_count(maps)
  except (OSError, ValueError):
    return False
  if held <= share * most:
    return False
  jax.clear_caches()
  return True


def cache_dir(environ=os.environ) -> pathlib.Path | None:
  """Where training keeps compiled code: $TELLO_MJ_COMPILE_CACHE (None where it is "off"), else
  tello-mj/jax in $XDG_CACHE_HOME or ~/.cache."""
  chosen = environ.get(CACHE_ENV, "")
  if chosen.lower() == "off":
    return None
  if chosen:
    return pathlib.Path(chosen)
  return pathlib.Path(environ.get("XDG_CACHE_HOME") or pathlib.Path.home() / ".cache") / "tello-mj" / "jax"


def use_disk_cache(directory: pathlib.Path | None = None) -> pathlib.Path | None:
  """Keeps compiled code that took over CACHE_MIN_SECONDS in `directory` (default `cache_dir()`)
  from now on in this process, its oldest files dropped past CACHE_MAX_BYTES (`prune`), and
  returns it; None where it is off or cannot be created. A directory the process already chose
  (jax_compilation_cache_dir) is kept as it is."""
  if jax.config.jax_compilation_cache_dir:
    return pathlib.Path(jax.config.jax_compilation_cache_dir)
  directory = cache_dir() if directory is None else pathlib.Path(directory)
  if directory is None:
    return None
  try:
    directory.mkdir(parents=True, exist_ok=True)
  except OSError:
    return None
  prune(directory)
  jax.config.update("jax_persistent_cache_min_compile_time_secs", CACHE_MIN_SECONDS)
  jax.config.update("jax_compilation_cache_dir", str(directory))
  return directory


def prune(directory: pathlib.Path, most: int = CACHE_MAX_BYTES) -> int:
  """Deletes the oldest of JAX's cache entries in `directory` (by modification time) where they
  hold more than `most` bytes, down to half of it; returns how many. Only files named as JAX names
  its entries (CACHE_ENTRY) are counted or deleted: the directory may be a user's, holding other
  files. (JAX's own size limit needs the filelock package, not one of tello-mj's dependencies.)"""
  entries = []
  for path in directory.iterdir():
    try:
      if CACHE_ENTRY.search(path.name) and path.is_file() and not path.is_symlink():
        stat = path.stat()
        entries.append((stat.st_mtime, stat.st_size, path))
    except OSError:
      continue
  held, dropped = sum(size for _, size, _ in entries), 0
  if held <= most:
    return 0
  for _, size, path in sorted(entries):
    if held <= most // 2:
      break
    path.unlink(missing_ok=True)
    held, dropped = held - size, dropped + 1
  return dropped
