"""Recurrent pilot benchmarks: training throughput (real steps per second) on batches of whole
flights against the thesis network's step at batch 32 (the same run), and the policy's latency per
command.

    python -m bench.bench_recurrent

Writes its section into docs/benchmarks.md between `recurrent` markers. Flights are random images
whose lengths are drawn like oracle flights' (mean 19.6, sd 7.3 commands, 2-58, as collection seed
0); "today" is the training's batching (flights of similar length together, the encoder on real
steps only), "plain" the padded batches of shuffled flights it replaced.
"""

import argparse
import datetime
import os
import platform
import statistics
import time

os.environ.setdefault("LP_NUM_THREADS", "0")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from research import docs  # noqa: E402
from train_jax import adam, history, model, recurrent, sequences, train  # noqa: E402

WEIGHTS = jnp.asarray(train.TrainConfig().class_weights)


def _flight(rng, n: int) -> dict:
  return {"images": rng.integers(0, 256, (n, 120, 160), dtype=np.uint8),
          "sensors": rng.random((n, 3), dtype=np.float32), "prev_commands": rng.integers(-1, 5, (n, 2)),
          "labels": rng.integers(0, 5, n).astype(np.int8), "optimal": np.full(n, 31, np.uint8)}


def _lengths(rng, n: int) -> np.ndarray:
  return np.clip(np.round(rng.normal(19.6, 7.3, n)), 2, 58).astype(int)


def _rate(step, state, batches, repeats: int) -> float:
  """Median real steps/s over `repeats` passes of the batches (after a pass that compiles)."""
  for batch in batches:
    state, loss = step(state, batch)
  jax.block_until_ready(loss)
  real = sum(float(b["mask"].sum()) for b in batches)
  rates = []
  for _ in range(repeats):
    t0 = time.perf_counter()
    for batch in batches:
      state, loss = step(state, batch)
    jax.block_until_ready(loss)
    rates.append(real / (time.perf_counter() - t0))
  return statistics.median(rates)


def _plain(flights: list[dict], batch: int) -> dict:
  """The batching before packing: every (B, T) step through the encoder."""
  packed = sequences.pad(flights, batch)
  b, t = packed["mask"].shape
  out = {k: packed[k] for k in ("labels", "optimal", "mask")}
  for k in ("images", "sensors", "prev_commands"):
    grid = np.zeros((b * t + 1, *packed[k].shape[1:]), packed[k].dtype)
    grid[packed["where"]] = packed[k]
    out[k] = grid[:-1].reshape(b, t, *packed[k].shape[1:])
  return out


def _plain_step(state, batch, l2=0.005, lr=1e-3):
  def loss(params):
    logits = recurrent.apply(params, batch["images"], batch["sensors"], batch["prev_commands"], batch["mask"] > 0)
    return train.weighted_nll(jax.nn.log_softmax(logits), batch, WEIGHTS, "label")
  value, grads = jax.value_and_grad(loss)(state.params)
  return adam.update(grads, state, lr=lr), value


def training_rates(flights: int, hidden: int, n_flights: int, repeats: int) -> tuple[float, float, float]:
  """(today's, plain, thesis network) real steps/s on `n_flights` flights in batches of `flights`."""
  rng = np.random.default_rng(0)
  data = sequences.FlightBatches([_flight(rng, n) for n in _lengths(rng, n_flights)], flights)
  rec = adam.init(recurrent.init(jax.random.PRNGKey(0), recurrent.RecurrentArchitecture(hidden=hidden)))
  today = list(data.epoch(0))
  rec_rate = _rate(lambda s, b: sequences.train_step(s, b, WEIGHTS, 0.005, 1e-3, "label"), rec, today, repeats)
  plain = [_plain([data.flights[j] for j in rows], flights) for rows in
           [np.arange(i, i + flights) for i in range(0, n_flights - flights + 1, flights)]]
  plain_rate = _rate(jax.jit(_plain_step), rec, plain, repeats)
  cnn = adam.init(model.init(jax.random.PRNGKey(0)))
  rows = {k: np.concatenate([f[k] for f in data.flights]) for k in data.flights[0]}
  cnn_batches = [train.pad_batch({k: v[i:i + 32] for k, v in rows.items()}, 32)
                 for i in range(0, len(rows["labels"]) - 31, 32)]
  cnn_rate = _rate(lambda s, b: train.train_step(s, b, WEIGHTS, 0.005, 1e-3, False), cnn, cnn_batches, repeats)
  return rec_rate, plain_rate, cnn_rate


def latency_ms(hidden: int, calls: int) -> tuple[float, float, float]:
  """Median ms per command, one flight at a time, of the recurrent step, the thesis network and the
  history network (8 commands, 3 frames, its context built as the policy builds it)."""
  rng = np.random.default_rng(1)
  params = recurrent.init(jax.random.PRNGKey(0), recurrent.RecurrentArchitecture(hidden=hidden))
  cnn = model.init(jax.random.PRNGKey(0))
  arch = model.Architecture(n_prev=8, frames=3)
  long = model.init(jax.random.PRNGKey(0), arch)
  context = history.HistoryState(arch.n_prev, arch.frames)
  step, logits = jax.jit(recurrent.step), jax.jit(model.apply)
  image = rng.integers(0, 256, (1, 120, 160), dtype=np.uint8)
  sensors, prev = np.zeros((1, 3), np.float32), np.full((1, 2), -1, np.int32)
  h = recurrent.initial_state(params, 1)
  out = []
  def with_history():
    images, commands = context.step(image, prev)
    return logits(long, images, sensors, commands)

  for fn in (lambda: step(params, h, image, sensors, prev)[0], lambda: logits(cnn, image, sensors, prev),
             with_history):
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
  parser.add_argument("--n-flights", type=int, default=8 * 16 * 2, help="flights per pass")
  parser.add_argument("--hidden", type=int, default=64)
  parser.add_argument("--repeats", type=int, default=3)
  parser.add_argument("--no-write", action="store_true")
  args = parser.parse_args()
  rec_rate, plain_rate, cnn_rate = training_rates(args.flights, args.hidden, args.n_flights, args.repeats)
  rec_ms, cnn_ms, hist_ms = latency_ms(args.hidden, 200)
  begin, end = docs.markers("recurrent")
  lines = [begin, "## Recurrent pilot: training and latency", "",
           f"{datetime.date.today()}, `python -m bench.bench_recurrent --flights {args.flights} --n-flights "
           f"{args.n_flights} --hidden {args.hidden}` on {platform.machine()}, {os.cpu_count()} cores, JAX "
           f"{jax.__version__} (CPU). Random 160x120 flights of oracle-like lengths; real steps per "
           f"second (padding not counted), medians of {args.repeats} passes after one that compiles.", "",
           "| network | batch | training samples/s | ms per command (one flight) |", "|---|---|---:|---:|",
           f"| recurrent (GRU {args.hidden}), today's batching | {args.flights} flights, similar lengths, "
           f"encoder on real steps | {rec_rate:,.0f} | {rec_ms:.2f} |",
           f"| recurrent, plain padded batches | {args.flights} shuffled flights | {plain_rate:,.0f} | |",
           f"| thesis network | 32 samples | {cnn_rate:,.0f} | {cnn_ms:.2f} |",
           f"| history network (8 commands, 3 frames) | | | {hist_ms:.2f} |", "",
           f"Recurrent / thesis training throughput: {rec_rate / cnn_rate:.2f}x (plain batches: "
           f"{plain_rate / cnn_rate:.2f}x).", end]
  section = "\n".join(lines)
  print(section)
  if not args.no_write:
    docs.write_section("recurrent", section)


if __name__ == "__main__":
  main()
