"""Recurrent pilot benchmarks: training throughput on batches of whole flights against the thesis
network's step at batch 32 (the same run), and the policy's latency per command.

    python bench/bench_recurrent.py

Writes its section into docs/benchmarks.md between `recurrent` markers. Flights are random images
of `--steps` steps (the mean optimal path is ~21 commands), all real (no padding).
"""

import argparse
import datetime
import os
import pathlib
import platform
import statistics
import sys
import time

os.environ.setdefault("LP_NUM_THREADS", "0")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tools"))  # docs.py
import docs  # noqa: E402
from train_jax import adam, model, recurrent, sequences, train  # noqa: E402

WEIGHTS = jnp.asarray(train.TrainConfig().class_weights)


def _flights(rng, b: int, t: int) -> dict:
  return {"images": rng.integers(0, 256, (b, t, 120, 160), dtype=np.uint8),
          "sensors": rng.random((b, t, 3), dtype=np.float32), "prev_commands": rng.integers(-1, 5, (b, t, 2)),
          "labels": rng.integers(0, 5, (b, t)).astype(np.int32), "optimal": np.ones((b, t), np.int32),
          "mask": np.ones((b, t), np.float32)}


def _rate(step, state, batches, samples_per_step: int, repeats: int) -> float:
  """Median samples/s over `repeats` passes of the batches (after one warm-up step)."""
  state, loss = step(state, batches[0])
  jax.block_until_ready(loss)
  rates = []
  for _ in range(repeats):
    t0 = time.perf_counter()
    for batch in batches:
      state, loss = step(state, batch)
    jax.block_until_ready(loss)
    rates.append(samples_per_step * len(batches) / (time.perf_counter() - t0))
  return statistics.median(rates)


def training_rates(flights: int, steps: int, hidden: int, n_batches: int, repeats: int) -> tuple[float, float]:
  rng = np.random.default_rng(0)
  rec = adam.init(recurrent.init(jax.random.PRNGKey(0), recurrent.RecurrentArchitecture(hidden=hidden)))
  rec_batches = [_flights(rng, flights, steps) for _ in range(n_batches)]
  rec_rate = _rate(lambda s, b: sequences.train_step(s, b, WEIGHTS, 0.005, 1e-3, "label"), rec, rec_batches,
                   flights * steps, repeats)
  cnn = adam.init(model.init(jax.random.PRNGKey(0)))
  cnn_batches = [train.pad_batch({k: v.reshape(-1, *v.shape[2:])[:32] for k, v in b.items() if k != "mask"}, 32)
                 for b in rec_batches for _ in range(max(1, flights * steps // 32))]
  cnn_rate = _rate(lambda s, b: train.train_step(s, b, WEIGHTS, 0.005, 1e-3, False), cnn, cnn_batches, 32, repeats)
  return rec_rate, cnn_rate


def latency_ms(hidden: int, calls: int) -> tuple[float, float]:
  """Median ms per command of the recurrent step and of the thesis network, one flight at a time."""
  rng = np.random.default_rng(1)
  params = recurrent.init(jax.random.PRNGKey(0), recurrent.RecurrentArchitecture(hidden=hidden))
  cnn = model.init(jax.random.PRNGKey(0))
  step, logits = jax.jit(recurrent.step), jax.jit(model.apply)
  image = rng.integers(0, 256, (1, 120, 160), dtype=np.uint8)
  sensors, prev = np.zeros((1, 3), np.float32), np.full((1, 2), -1, np.int32)
  h = recurrent.initial_state(params, 1)
  out = []
  for fn in (lambda: step(params, h, image, sensors, prev)[0], lambda: logits(cnn, image, sensors, prev)):
    np.asarray(fn())
    times = []
    for _ in range(calls):
      t0 = time.perf_counter()
      np.asarray(fn())
      times.append(time.perf_counter() - t0)
    out.append(1e3 * statistics.median(times))
  return tuple(out)


def main():
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--flights", type=int, default=8, help="flights per batch")
  parser.add_argument("--steps", type=int, default=24, help="steps per flight")
  parser.add_argument("--hidden", type=int, default=64)
  parser.add_argument("--batches", type=int, default=6)
  parser.add_argument("--repeats", type=int, default=3)
  parser.add_argument("--no-write", action="store_true")
  args = parser.parse_args()
  rec_rate, cnn_rate = training_rates(args.flights, args.steps, args.hidden, args.batches, args.repeats)
  rec_ms, cnn_ms = latency_ms(args.hidden, 200)
  begin, end = docs.markers("recurrent")
  lines = [begin, "## Recurrent pilot: training and latency", "",
           f"{datetime.date.today()}, `python bench/bench_recurrent.py --flights {args.flights} --steps "
           f"{args.steps} --hidden {args.hidden}` on {platform.machine()}, {os.cpu_count()} cores, JAX "
           f"{jax.__version__} (CPU). Random 160x120 flights, every step real; medians of {args.repeats} passes.", "",
           "| network | batch | training samples/s | ms per command (one flight) |", "|---|---|---:|---:|",
           f"| recurrent (GRU {args.hidden}) | {args.flights} flights x {args.steps} steps | {rec_rate:,.0f} | "
           f"{rec_ms:.2f} |",
           f"| thesis network | 32 samples | {cnn_rate:,.0f} | {cnn_ms:.2f} |", "",
           f"Recurrent / thesis training throughput: {rec_rate / cnn_rate:.2f}x.", end]
  section = "\n".join(lines)
  print(section)
  if not args.no_write:
    docs.write_section("recurrent", section)


if __name__ == "__main__":
  main()
