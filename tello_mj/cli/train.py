"""`tello-mj train`: train the thesis network (or the recurrent pilot, or the history baseline) on a dataset."""

import argparse
import pathlib

from tello_mj.choices import ARCHS
from tello_mj.cli.common import (
  CliError,
  add_config,
  build_config,
  config_fields,
  non_negative_float,
  positive_int,
  seed,
  writable_dir,
)


def add(commands) -> None:
  tr = commands.add_parser("train", help="train the thesis CNN (or a recurrent pilot) on a dataset (pure JAX)",
                           description="Trains with class-weighted cross-entropy and Adam, keeps the "
                           "epoch with the best validation macro-F1, and writes model.npz, "
                           "model.json, metrics.json, confusion.png and history.json into --out. "
                           "Every other setting is a field of TrainConfig, set with --config (docs/cli.md).")
  tr.add_argument("--data", type=pathlib.Path, required=True, help="dataset (.h5) from collect")
  tr.add_argument("--out", type=pathlib.Path, required=True, help="run directory, e.g. runs/NAME")
  add_config(tr, "TrainConfig")
  tr.add_argument("--arch", choices=ARCHS, default=None,
                  help="thesis: the thesis CNN on one step (default); recurrent: its encoder and a GRU over whole "
                  "flights, a pilot with memory; history: the thesis CNN given its flight's last commands")
  tr.add_argument("--epochs", type=positive_int, default=None, help="epoch budget (default 100)")
  tr.add_argument("--batch", type=positive_int, default=None,
                  help="batch size: samples (default 32), or whole flights for --arch recurrent (default 8)")
  tr.add_argument("--patience", type=positive_int, default=None,
                  help="epochs without a better validation score before stopping (default 10)")
  tr.add_argument("--seed", type=seed, default=None, help="initialisation and shuffling seed, 0..2**63-1 (default 0)")
  tr.add_argument("--augment", action="store_true", default=None,
                  help="draw another exposure, gamma, black and white level and sensor noise for every training "
                  "image (every flight for --arch recurrent; no rendering cost)")
  tr.add_argument("--cache-gb", type=non_negative_float, default=None,
                  help="hold the training split in memory when it fits (default 4 GB)")
  tr.add_argument("--resume", action="store_true", help="continue from --out/checkpoint.npz")
  tr.set_defaults(run=_train)


def _train(args: argparse.Namespace) -> None:
  from tello_mj.pipeline import dataset, report
  from train_jax import checkpoint, train
  if not args.data.exists():
    raise CliError(f"--data {args.data}: no such file")
  fields = config_fields(args, ("arch", "epochs", "batch", "patience", "seed", "augment"))
  if args.cache_gb is not None:
    fields["cache_bytes"] = round(args.cache_gb * 2**30)
  config = build_config(train.TrainConfig, fields)
  recurrent = config.arch == "recurrent"
  with dataset.Dataset(args.data) as data:  # a bad file: one line, exit 2
    n_train = len(data.split_flights("train")) if recurrent else len(data.split_indices("train"))
  unit = "flights" if recurrent else "samples"
  if n_train and config.batch_size > n_train:
    raise CliError(f"batch {config.batch_size:,} is larger than the train split ({n_train:,} {unit} of "
                   f"{args.data}); use --batch {n_train:,} or less")
  held = [name for name in ("model.npz", "checkpoint.npz") if (args.out / name).exists()]
  if held and not args.resume:
    raise CliError(f"--out {args.out} holds a training run ({' and '.join(held)}); add --resume to go on with it, "
                   "or give another --out (or delete that one)")
  writable_dir(args.out)
  try:
    result = train.fit(config, args.data, args.out, resume=args.resume)
  except checkpoint.CheckpointError as e:
    raise CliError(str(e)) from None
  test = result["test"]
  score = train.SELECT_BY[config.target]
  print(f"trained {result['epochs']} epochs; best validation {score.replace('_', ' ').replace('macro f1', 'macro-F1')} "
        f"{100 * result['best_val_' + score]:.2f}%")
  print(f"test: accuracy {100 * test['accuracy']:.2f}%, macro-F1 {100 * test['macro_f1']:.2f}%, "
        f"set accuracy {100 * test['set_accuracy']:.2f}% (prediction among the optimal commands)"
        f"{report.by_look(test)}")
  for name, row in test["per_class"].items():
    print(f"  {name:8s} precision {100 * row['precision']:5.1f}%  recall {100 * row['recall']:5.1f}%"
          f"  F1 {100 * row['f1']:5.1f}%  ({row['support']:,} samples)")
  print(f"model: {args.out / 'model.npz'} (+ model.json, metrics.json, confusion.png, history.json)")

