"""`tello-mj train`: train the thesis network (or the recurrent pilot, or the history baseline) on a dataset."""

import argparse
import pathlib

from tello_mj.cli.common import (
  CliError,
  add_l2,
  add_lr,
  add_network_options,
  check_network_options,
  non_negative_float,
  positive_int,
  seed,
  writable_dir,
)


def add(commands) -> None:
  tr = commands.add_parser("train", help="train the thesis CNN (or a recurrent pilot) on a dataset (pure JAX)",
                           description="Trains with class-weighted cross-entropy and Adam, keeps the "
                           "epoch with the best validation macro-F1, and writes model.npz, "
                           "model.json, metrics.json, confusion.png and history.json into --out.")
  tr.add_argument("--data", type=pathlib.Path, required=True, help="dataset (.h5) from collect")
  tr.add_argument("--out", type=pathlib.Path, required=True, help="run directory, e.g. runs/NAME")
  tr.add_argument("--epochs", type=positive_int, default=100, help="epoch budget (default 100)")
  tr.add_argument("--batch", type=positive_int, default=None,
                  help="batch size: samples (default 32), or whole flights for --arch recurrent (default 8)")
  tr.add_argument("--patience", type=positive_int, default=10,
                  help="epochs without a better validation macro-F1 before stopping (default 10)")
  tr.add_argument("--seed", type=seed, default=0, help="initialisation and shuffling seed, 0..2**63-1")
  tr.add_argument("--resume", action="store_true", help="continue from --out/checkpoint.npz")
  tr.add_argument("--bf16", action="store_true", help="compute in bfloat16 (for accelerators)")
  tr.add_argument("--target", choices=("label", "set"), default="label",
                  help="label: the search's command (default); set: any command of the optimal set "
                  "(the best epoch is then the one with the best validation set accuracy)")
  add_network_options(tr, "thesis: the thesis CNN on one step (default); recurrent: its encoder and a GRU "
                      "over whole flights, a pilot with memory; history: the thesis CNN given the last "
                      "--history commands and --frames images (recurrent and history hold the dataset in memory)")
  add_lr(tr)
  add_l2(tr)
  tr.add_argument("--cache-gb", type=non_negative_float, default=4.0,
                  help="hold the training split in memory when it fits (default 4 GB)")
  tr.set_defaults(run=_train)


def _train(args: argparse.Namespace) -> None:
  from tello_mj.pipeline import dataset, report
  if not args.data.exists():
    raise CliError(f"--data {args.data}: no such file")
  recurrent = args.arch == "recurrent"
  if args.batch is None:
    args.batch = 8 if recurrent else 32
  if args.bf16 and args.arch != "thesis":
    raise CliError("--bf16 is for the thesis network only")
  check_network_options(args)
  with dataset.Dataset(args.data) as data:  # a bad file: one line, exit 2
    n_train = len(data.split_flights("train")) if recurrent else len(data.split_indices("train"))
  unit = "flights" if recurrent else "samples"
  if n_train and args.batch > n_train:
    raise CliError(f"--batch {args.batch:,} is larger than the train split ({n_train:,} {unit} of "
                   f"{args.data}); use --batch {n_train:,} or less")
  if args.consistency and args.batch % 2:
    raise CliError(f"--consistency puts each flight and its twin in one batch: give an even --batch, not {args.batch}")
  writable_dir(args.out)
  from train_jax import checkpoint, train
  config = train.TrainConfig(epochs=args.epochs, batch=args.batch, patience=args.patience,
                             seed=args.seed, bf16=args.bf16, cache_bytes=round(args.cache_gb * 2**30),
                             target=args.target, arch=args.arch, hidden=args.hidden,
                             history=args.history, frames=args.frames, prev_commands=args.prev_commands,
                             augment=args.augment, augment_blur=args.augment_blur,
                             augment_blur_on=args.augment_blur_on, filters=args.filters, lr=args.lr, l2=args.l2,
                             consistency=args.consistency, input_norm=args.input_norm)
  try:
    result = train.fit(config, args.data, args.out, resume=args.resume)
  except checkpoint.CheckpointError as e:
    raise CliError(str(e)) from None
  test = result["test"]
  score = train.SELECT_BY[args.target]
  print(f"trained {result['epochs']} epochs; best validation {score.replace('_', ' ').replace('macro f1', 'macro-F1')} "
        f"{100 * result['best_val_' + score]:.2f}%")
  print(f"test: accuracy {100 * test['accuracy']:.2f}%, macro-F1 {100 * test['macro_f1']:.2f}%, "
        f"set accuracy {100 * test['set_accuracy']:.2f}% (prediction among the optimal commands)"
        f"{report.by_look(test)}")
  for name, row in test["per_class"].items():
    print(f"  {name:8s} precision {100 * row['precision']:5.1f}%  recall {100 * row['recall']:5.1f}%"
          f"  F1 {100 * row['f1']:5.1f}%  ({row['support']:,} samples)")
  print(f"model: {args.out / 'model.npz'} (+ model.json, metrics.json, confusion.png, history.json)")
