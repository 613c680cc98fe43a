"""train_jax's modules import each other one way: no cycle, counting imports inside functions; the
config that DAgger holds needs none of them."""

import ast
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _imports(path: pathlib.Path) -> set[str]:
  """The train_jax modules `path` imports anywhere in it (module level or inside a function)."""
  found = set()
  for node in ast.walk(ast.parse(path.read_text())):
    if isinstance(node, ast.ImportFrom) and node.module == "train_jax":
      found |= {alias.name for alias in node.names}
    elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("train_jax."):
      found.add(node.module.split(".")[1])
    elif isinstance(node, ast.Import):
      found |= {a.name.split(".")[1] for a in node.names if a.name.startswith("train_jax.")}
  return found


def test_train_jax_has_no_import_cycle():
  graph = {p.stem: _imports(p) for p in (ROOT / "train_jax").glob("*.py")}
  assert graph["sequences"] and "loss" in graph["sequences"]  # (the walk sees imports)
  done, path = set(), []

  def visit(module: str) -> None:
    assert module not in path, " -> ".join([*path[path.index(module):], module])
    if module in done:
      return
    path.append(module)
    for other in graph.get(module, ()):
      visit(other)
    path.pop()
    done.add(module)

  for module in graph:
    visit(module)


def test_dagger_config_loads_no_learning_library():
  """DaggerConfig holds a TrainConfig: train_jax.config, and with it the DAgger module, import no JAX."""
  code = "import sys, tello_mj.pipeline.dagger; print(sorted(m for m in ('jax', 'jaxlib') if m in sys.modules))"
  out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
  assert out.stdout.strip() == "[]"
