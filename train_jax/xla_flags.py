"""XLA's CPU compiler settings that training and flying run with, set before JAX starts its CPU
backend (XLA reads XLA_FLAGS then): this module imports no learning library, so `import train_jax`
sets them first.

`--xla_cpu_use_fusion_emitters=false`: XLA's older loop emitters for fused elementwise code, which
compile a training step in ~0.55x the time of the newer MLIR emitters and run it no slower, to the
same bits (docs/decisions.md). XLA aborts on a flag it does not know, so it is set only for the
jaxlib versions it was measured on, and never over a user's own setting of it.
"""

import importlib.metadata
import os

FLAG = "--xla_cpu_use_fusion_emitters=false"
MEASURED_ON = ("0.10.",)  # jaxlib version prefixes


def with_defaults(flags: str, jaxlib_version: str | None) -> str:
  """`flags` (XLA_FLAGS) with FLAG added where the jaxlib version is one it was measured on and the
  flags do not set it already."""
  if jaxlib_version is None or not jaxlib_version.startswith(MEASURED_ON) or FLAG.split("=")[0] in flags:
    return flags
  return f"{flags} {FLAG}".strip()


def set_defaults() -> None:
  try:
    version = importlib.metadata.version("jaxlib")
  except importlib.metadata.PackageNotFoundError:
    version = None
  flags = os.environ.get("XLA_FLAGS", "")
  wanted = with_defaults(flags, version)
  if wanted != flags:
    os.environ["XLA_FLAGS"] = wanted
