"""The thesis network's training step: train_jax against Keras 3 on TensorFlow, side by side, and a
roofline of both.

Keras runs in an environment of its own (`bench/.keras-venv`, made on first use with
tensorflow-cpu; never a dependency of tello-mj) through bench/keras_thesis.py; the JAX step runs
here. The two are measured in turns, each repeat one Keras `fit` epoch and as many JAX steps. The
roofline puts each block's forward and backward pass at batch 32 (timed alone, in both) beside its
arithmetic and the machine's measured peaks: a large float32 matrix product (FLOP/s) and a large
array copy (bytes/s).

    python -m bench.bench_keras --steps 200 --repeats 3

Writes its section into docs/benchmarks.md between `keras` markers.
"""

import argparse
import datetime
import json
import os
import pathlib
import platform
import statistics
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from research import docs
from train_jax import adam, model, train

VENV = pathlib.Path(os.environ.get("TELLO_MJ_KERAS_VENV", pathlib.Path(__file__).parent / ".keras-venv"))
TENSORFLOW = "tensorflow-cpu==2.21.0"
SCRIPT = pathlib.Path(__file__).parent / "keras_thesis.py"
BATCH = 32


def keras_python() -> pathlib.Path:
  """The Keras environment's python, made (with TENSORFLOW) when missing."""
  python = VENV / "bin" / "python"
  if not python.exists():
    subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
    subprocess.run([str(python), "-m", "pip", "install", "-q", TENSORFLOW], check=True)
  return python


def keras(steps: int, blocks: bool = False) -> dict:
  command = [str(keras_python()), str(SCRIPT), "--steps", str(steps), *(["--blocks"] if blocks else [])]
  env = {**os.environ, "CUDA_VISIBLE_DEVICES": ""}
  out = subprocess.run(command, check=True, capture_output=True, text=True, env=env).stdout
  return json.loads(out.strip().splitlines()[-1])


def jax_rate(steps: int, state=None):
  """Samples/s of train.train_step over `steps` batches of 32 (compiled before), and the state."""
  rng = np.random.default_rng(0)
  batches = [train.pad_batch({"images": rng.integers(0, 256, (BATCH, 120, 160), dtype=np.uint8),
                              "sensors": rng.random((BATCH, 3), dtype=np.float32),
                              "prev_commands": rng.integers(-1, 5, (BATCH, 2)),
                              "labels": rng.integers(0, 5, BATCH)}, BATCH) for _ in range(8)]
  weights = jnp.asarray(train.TrainConfig().class_weights)
  state = adam.init(model.init(jax.random.PRNGKey(0))) if state is None else state
  state, loss = train.train_step(state, batches[0], weights, 0.005, 1e-3, False)
  loss.block_until_ready()
  t0 = time.perf_counter()
  for i in range(steps):
    state, loss = train.train_step(state, batches[i % len(batches)], weights, 0.005, 1e-3, False)
  loss.block_until_ready()
  return steps * BATCH / (time.perf_counter() - t0), state


def _median_ms(f, *args, calls: int = 50, repeats: int = 5) -> float:
  jax.block_until_ready(f(*args))
  times = []
  for _ in range(repeats):
    t0 = time.perf_counter()
    for _ in range(calls):
      out = f(*args)
    jax.block_until_ready(out)
    times.append((time.perf_counter() - t0) / calls * 1e3)
  return statistics.median(times)


def peaks() -> tuple[float, float]:
  """(GFLOP/s of a 2048 x 2048 float32 matrix product, GB/s of adding 1 to a 256 MB array) here."""
  a = jnp.asarray(np.random.default_rng(0).random((2048, 2048), np.float32))
  flops = 2 * 2048 ** 3 / (_median_ms(jax.jit(lambda x: x @ x), a, calls=10) / 1e3) / 1e9
  big = jnp.zeros(64 * 2 ** 20, jnp.float32)
  copy = jax.jit(lambda x: x + 1.0)  # reads and writes 256 MB
  bandwidth = 2 * big.nbytes / (_median_ms(copy, big, calls=10) / 1e3) / 1e9
  return flops, bandwidth


def blocks() -> list[dict]:
  """Each block of the network alone at batch 32: its forward + backward FLOPs (multiply-adds
  x 2: forward, weight gradient and, but for the first block, input gradient), the activations it
  reads and writes (bytes: input, conv output, pooled output, each there and back), and the time
  train_jax takes for it (model.block, as training runs it)."""
  arch, rows = model.Architecture(), []
  h, w, c = arch.height, arch.width, 1
  for i, (f, k) in enumerate(zip(arch.filters, arch.kernels)):
    oh, ow = h - k + 1, w - k + 1
    macs = oh * ow * k * k * c * f
    flops = 2 * macs * (2 if i == 0 else 3) * BATCH
    moved = 4 * BATCH * (h * w * c + oh * ow * f + (oh // 2) * (ow // 2) * f) * 2
    rng = np.random.default_rng(i)
    x = jnp.asarray(rng.random((BATCH, h, w, c), np.float32))
    wt = jnp.asarray(rng.normal(0, 0.1, (k, k, c, f)).astype(np.float32))
    b = jnp.zeros(f, jnp.float32)
    argnums = (1, 2) if i == 0 else (0, 1, 2)
    step = jax.jit(jax.grad(lambda x, wt, b: jnp.sum(model.block(x, wt, b)), argnums=argnums))
    rows.append({"block": i + 1, "shape": f"{h}x{w}x{c} -> {oh // 2}x{ow // 2}x{f}, {k}x{k}",
                 "gflop": flops / 1e9, "mb": moved / 1e6, "jax_ms": _median_ms(step, x, wt, b)})
    h, w, c = oh // 2, ow // 2, f
  return rows


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--steps", type=int, default=200)
  parser.add_argument("--repeats", type=int, default=3)
  args = parser.parse_args()
  rates = {"jax": [], "keras": []}
  state = None
  for r in range(args.repeats):  # in turns: the machine's load drifts
    result = keras(args.steps, blocks=r == 0)
    rates["keras"].append(result["fit"][0])
    if r == 0:
      keras_blocks, versions = result["blocks_ms"], (result["tensorflow"], result["keras"])
    rate, state = jax_rate(args.steps, state)
    rates["jax"].append(rate)
    print({k: round(v[-1]) for k, v in rates.items()}, flush=True)
  med = {k: statistics.median(v) for k, v in rates.items()}
  flops, bandwidth = peaks()
  rows = blocks()
  lines = [docs.markers("keras")[0], "## Training step against Keras, and its roofline", "",
           f"{datetime.date.today()}, `python -m bench.bench_keras --steps {args.steps} --repeats {args.repeats}` on "
           f"{platform.machine()}, {os.cpu_count()} cores; JAX {jax.__version__}, TensorFlow {versions[0]}, "
           f"Keras {versions[1]} (its own environment). The thesis network at batch {BATCH}, class-weighted "
           "cross-entropy, L2 0.005, Adam; random data in memory; median of the repeats, measured in turns "
           "(a Keras `fit` epoch of the same steps, after one warm-up epoch, then the JAX steps).", "",
           "| framework | samples/s (median) | every repeat |", "|---|---:|---|"]
  for name, label in (("keras", "Keras `model.fit`"), ("jax", "`train_jax.train.train_step`")):
    lines.append(f"| {label} | {med[name]:,.0f} | {', '.join(f'{v:,.0f}' for v in rates[name])} |")
  lines += ["", f"train_jax / Keras: **{med['jax'] / med['keras']:.2f}x**.", "",
            f"Measured peaks here: {flops:,.0f} GFLOP/s (a 2048 x 2048 float32 matrix product), {bandwidth:,.1f} "
            "GB/s (adding 1 to a 256 MB array into a fresh one, as XLA writes its outputs: the first touch of new "
            "memory is part of it on this machine). Each block alone, forward and backward at batch 32 (the first "
            "block needs no input gradient):", "",
            "| block | shape | GFLOP | activations moved | bound at peak (compute, memory) | train_jax | Keras |",
            "|---|---|---:|---:|---:|---:|---:|"]
  for row, keras_ms in zip(rows, keras_blocks):
    compute, memory = row["gflop"] / flops * 1e3, row["mb"] / 1e3 / bandwidth * 1e3
    lines.append(f"| {row['block']} | {row['shape']} | {row['gflop']:.3f} | {row['mb']:.0f} MB | {compute:.1f} ms, "
                 f"{memory:.1f} ms | {row['jax_ms']:.1f} ms ({row['gflop'] / row['jax_ms'] * 1e3:.0f} GFLOP/s) | "
                 f"{keras_ms:.1f} ms ({row['gflop'] / keras_ms * 1e3:.0f} GFLOP/s) |")
  total = sum(r["gflop"] for r in rows) / BATCH * 1e3
  lines += ["", f"The blocks' arithmetic is {total:.0f} MFLOP a training sample (the dense layers add "
            "0.1 MFLOP): at the measured matrix-product peak that is "
            f"{flops * 1e3 / total:,.0f} samples/s; at the copy bandwidth the activations alone allow "
            f"{bandwidth * 1e3 / (sum(r['mb'] for r in rows) / BATCH):,.0f}.", docs.markers("keras")[1]]
  docs.write_section("keras", "\n".join(lines))


if __name__ == "__main__":
  main()
