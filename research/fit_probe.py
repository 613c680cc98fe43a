"""Is the network short of capacity, held back by its L2 penalty, or noisy between epochs? A probe.

    python -m research.fit_probe --data runs/dagger-50k/data.h5 --samples 8000 --epochs 12 --l2 0.005,0

Trains on the first --samples training samples (file order) once per L2 weight, target `set`, and
after each epoch reports the set accuracy on those samples and on the first --val validation
samples, for the weights and for their running average (EMA with decay --ema, zero start and bias
correction as Adam's moments). Writes a section `fit-probe` into docs/research/results.md.
"""

import argparse
import datetime
import os
import pathlib
import platform

import jax
import jax.numpy as jnp
import numpy as np

from research import docs
from tello_mj.pipeline.dataset import Dataset
from train_jax import adam, metrics, model, train


def set_accuracy(params, rows: dict, batch: int = 256) -> float:
  """metrics.set_accuracy of the model's predictions on in-memory `rows`."""
  predictions = []
  for i in range(0, len(rows["labels"]), batch):
    b = train.pad_batch({k: v[i:i + batch] for k, v in rows.items()}, batch)
    p = train.predict(params, b["images"], b["sensors"], b["prev_commands"])
    predictions.append(np.asarray(p)[:min(batch, len(rows["labels"]) - i)])
  return metrics.set_accuracy(rows["optimal"], np.concatenate(predictions))


@jax.jit
def _ema_step(ema, params, decay):
  return jax.tree_util.tree_map(lambda e, p: decay * e + (1 - decay) * p, ema, params)


def probe(rows: dict, val: dict, l2: float, epochs: int, decay: float, seed: int = 0) -> list[dict]:
  config = train.TrainConfig(l2=l2, target="set", seed=seed)
  weights = jnp.asarray(config.class_weights, jnp.float32)
  state = adam.init(model.init(jax.random.PRNGKey(seed), model.Architecture()))
  ema, steps = jax.tree_util.tree_map(jnp.zeros_like, state.params), 0
  rng, n, out = np.random.default_rng(seed), len(rows["labels"]), []

  def average(step, state, loss, n_rows):
    nonlocal ema, steps
    ema, steps = _ema_step(ema, state.params, decay), steps + 1

  for epoch in range(epochs):
    order = rng.permutation(n)
    batches = ({k: v[order[i:i + config.batch]] for k, v in rows.items()}
               for i in range(0, n - config.batch + 1, config.batch))
    state, _ = train.run_epoch(state, batches, weights, config, on_step=average)
    averaged = jax.tree_util.tree_map(lambda e: e / (1 - decay ** steps), ema)
    out.append({"epoch": epoch + 1, "train": set_accuracy(state.params, rows), "val": set_accuracy(state.params, val),
                "ema_train": set_accuracy(averaged, rows), "ema_val": set_accuracy(averaged, val)})
    print(l2, out[-1], flush=True)
  return out


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--data", type=pathlib.Path, required=True)
  parser.add_argument("--samples", type=int, default=8000)
  parser.add_argument("--val", type=int, default=3000)
  parser.add_argument("--epochs", type=int, default=12)
  parser.add_argument("--l2", default="0.005,0")
  parser.add_argument("--ema", type=float, default=0.999)
  args = parser.parse_args()
  with Dataset(args.data) as data:
    rows = data.read(np.sort(data.split_indices("train"))[:args.samples])
    val = data.read(np.sort(data.split_indices("val"))[:args.val])
  runs = {float(l2): probe(rows, val, float(l2), args.epochs, args.ema) for l2 in args.l2.split(",")}
  begin, end = docs.markers("fit-probe")
  lines = [begin, "## Training probe: capacity, L2 and weight averaging", "",
           f"{datetime.date.today()}, `python -m research.fit_probe --data {args.data} --samples {args.samples} "
           f"--epochs {args.epochs} --l2 {args.l2}` on {platform.machine()}, {os.cpu_count()} cores. Set "
           f"accuracy on the {len(rows['labels']):,} training samples and the first {len(val['labels']):,} "
           f"validation samples in file order (in a DAgger file, round 0's oracle flights), for the weights and their "
           f"running average (decay {args.ema}).", "",
           "| L2 | epoch | train | validation | averaged: train | averaged: validation |",
           "|---:|---:|---:|---:|---:|---:|"]
  for l2, history in runs.items():
    for h in history:
      lines.append(f"| {l2:g} | {h['epoch']} | {100 * h['train']:.1f}% | {100 * h['val']:.1f}% | "
                   f"{100 * h['ema_train']:.1f}% | {100 * h['ema_val']:.1f}% |")
  lines.append(end)
  docs.write_section("fit-probe", "\n".join(lines), docs.RESULTS)


if __name__ == "__main__":
  main()
