"""Training benchmarks: jitted step throughput at batch 32, policy latency (1 and 64 at once),
data-loader throughput, and one real epoch on a collected dataset.

Run with `make bench`. Writes its section into docs/benchmarks.md between `train` markers.
"""

import argparse
import datetime
import functools
import os
import pathlib
import platform
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from research import docs  # noqa: E402
from tello_mj.pipeline import collect  # noqa: E402
from tello_mj.pipeline.dataset import Dataset  # noqa: E402
from train_jax import adam, augment, model, train  # noqa: E402

BEGIN, END = docs.markers("train")


def _random_batch(rng, n):
  return train.pad_batch({"images": rng.integers(0, 256, (n, 120, 160), dtype=np.uint8),
                          "sensors": rng.random((n, 3), dtype=np.float32),
                          "prev_commands": rng.integers(-1, 5, (n, 2)),
                          "labels": rng.integers(0, 5, n)}, n)


@jax.jit
def _reference_step(state, batch, weights):
  """train.train_step with the plain network (XLA convolutions, automatic differentiation)."""
  loss, grads = jax.value_and_grad(functools.partial(train.loss_fn, forward=model.apply_reference))(
      state.params, batch, weights, 0.005)
  return adam.update(grads, state), loss


def step_throughput(batch: int, steps: int, repeats: int) -> tuple[float, float]:
  """Median samples/s of train.train_step and of the reference step, measured in turns."""
  rng = np.random.default_rng(0)
  batches = [_random_batch(rng, batch) for _ in range(8)]
  weights = jnp.asarray(train.TrainConfig().class_weights)
  steps_by_name = {"fast": lambda s, b: train.train_step(s, b, weights, 0.005, 1e-3, False),
                   "reference": lambda s, b: _reference_step(s, b, weights)}
  states = {name: adam.init(model.init(jax.random.PRNGKey(0))) for name in steps_by_name}
  rates = {name: [] for name in steps_by_name}
  for name, step in steps_by_name.items():
    for b in batches[:2]:
      states[name], loss = step(states[name], b)
    loss.block_until_ready()
  for _ in range(repeats):
    for name, step in steps_by_name.items():
      t0 = time.perf_counter()
      for i in range(steps):
        states[name], loss = step(states[name], batches[i % 8])
      loss.block_until_ready()
      rates[name].append(steps * batch / (time.perf_counter() - t0))
  return statistics.median(rates["fast"]), statistics.median(rates["reference"])


def policy_latency(n: int, calls: int) -> float:
  """Median ms of one jitted argmax call for n samples (warm)."""
  params = model.init(jax.random.PRNGKey(0))
  rng = np.random.default_rng(1)
  images = rng.integers(0, 256, (n, 120, 160), dtype=np.uint8)
  sensors, prev = np.zeros((n, 3), np.float32), np.full((n, 2), -1, np.int32)
  np.asarray(train.predict(params, images, sensors, prev))
  times = []
  for _ in range(calls):
    t0 = time.perf_counter()
    np.asarray(train.predict(params, images, sensors, prev))
    times.append(time.perf_counter() - t0)
  return 1e3 * statistics.median(times)


def loader_and_epoch(path: pathlib.Path, samples: int) -> tuple[float, float, float, int]:
  if not path.exists():
    collect.run(collect.CollectConfig(samples=samples, seed=11), path, workers=2)
  config = train.TrainConfig()
  with Dataset(path) as data:
    batches = train.Batches(data, "train", 32, 0, config.cache_bytes)
    t0 = time.perf_counter()
    n = sum(len(b["labels"]) for b in batches.epoch(0))
    loader = n / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    sum(len(b["labels"]) for b in augment.batches(batches.epoch(0), 0, 0))
    augmented = n / (time.perf_counter() - t0)
    state = adam.init(model.init(jax.random.PRNGKey(0)))
    weights = jnp.asarray(config.class_weights)
    t0 = time.perf_counter()
    for rows in batches.epoch(1):
      state, loss = train.train_step(state, train.pad_batch(rows, 32), weights, 0.005, 1e-3, False)
    loss.block_until_ready()
    epoch = time.perf_counter() - t0
  return loader, augmented, epoch, n


def main():
  parser = argparse.ArgumentParser(description=__doc__)
  parser.add_argument("--steps", type=int, default=200)
  parser.add_argument("--repeats", type=int, default=5)
  parser.add_argument("--data", type=pathlib.Path, default=pathlib.Path("bench/data-100k.h5"))
  parser.add_argument("--samples", type=int, default=100_000)
  parser.add_argument("--no-write", action="store_true")
  args = parser.parse_args()
  rate, reference = step_throughput(32, args.steps, args.repeats)
  print(f"step: {rate:,.0f} samples/s (reference {reference:,.0f})", flush=True)
  one, many = policy_latency(1, 300), policy_latency(64, 100)
  print(f"policy: {one:.2f} ms for 1, {many:.2f} ms for 64", flush=True)
  loader, augmented, epoch, n = loader_and_epoch(args.data, args.samples)
  print(f"loader {loader:,.0f}/s, epoch {epoch:.0f} s for {n:,}", flush=True)
  lines = [BEGIN, "## Training (train_jax)", "",
           f"{datetime.date.today()}, `make bench` (`bench/bench_train.py`), {platform.machine()}, "
           f"{os.cpu_count()} cores, JAX {jax.__version__} on {jax.devices()[0].platform}.", "",
           "| measure | value |", "|---|---|",
           f"| jitted train step, batch 32 (random data, median of {args.repeats} x {args.steps} steps) "
           f"| {rate:,.0f} samples/s |",
           "| the same step with `model.apply_reference` (XLA convolutions, autodiff), in turns with it "
           f"| {reference:,.0f} samples/s (the step above: {rate / reference:.2f}x) |",
           f"| policy, one command (jitted, warm, median of 300) | {one:.2f} ms |",
           f"| policy, 64 flights in one call (median of 100) | {many:.2f} ms ({many / one:.1f}x one call) |",
           f"| data loader alone, training split of a {args.samples:,}-sample file ({n:,} samples, in memory) "
           f"| {loader:,.0f} samples/s |",
           f"| the same with `train --augment` (`train_jax.augment`) | {augmented:,.0f} samples/s |",
           f"| one training epoch on those {n:,} samples (batch 32) | {epoch:,.0f} s ({n / epoch:,.0f} samples/s) |",
           END]
  section = "\n".join(lines)
  print(section)
  if not args.no_write:
    docs.write_section("train", section)


if __name__ == "__main__":
  main()
