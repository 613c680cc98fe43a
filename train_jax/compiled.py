"""Compiled code and the process's memory maps.

Every shape a jitted function meets is compiled code that stays mapped: XLA's CPU backend maps
three regions for each kernel, and the recurrent pilot's training step, compiled for each padded
batch shape (train_jax.sequences), takes some 800-2,700 maps a shape, more for longer flights. A
process past Linux's vm.max_map_count (65,530 by default) cannot map more: XLA's compiler fails
("Cannot allocate memory") and the process dies. `free_if_near_limit` drops JAX's compiled code
before that; what is needed again is compiled again, and results do not change.
"""

import jax

LIMIT = "/proc/sys/vm/max_map_count"
MAPS = "/proc/self/maps"
SHARE = 0.5  # of the limit: an epoch compiles ~25,000 maps' worth at most (docs/decisions.md)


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
