"""`tello-mj dagger`: dAgger rounds."""

import argparse
import json
import pathlib

from tello_mj.choices import ARCHS, ORACLES
from tello_mj.cli.common import (
  BATCH_FLIGHTS,
  CliError,
  add_appearance,
  add_config,
  add_workers_options,
  build_config,
  config_fields,
  executor,
  positive_int,
  samples,
  seed,
  writable_dir,
)
from tello_mj.sim import gl


def add(commands) -> None:
  dg = commands.add_parser("dagger", help="DAgger: fly the model, label with the oracle, retrain",
                           description="Round 0 collects oracle flights and trains; each later round "
                           "flies the current model (the oracle acting with probability beta^round), "
                           "labels every visited state with the oracle's optimal set, appends it and "
                           "retrains from the last weights. Rerun the same command to resume. Every other "
                           "setting is a field of DaggerConfig, set with --config (docs/cli.md).")
  dg.add_argument("--rounds", type=positive_int, default=None, help="rounds, round 0 included (required here or "
                  "in --config)")
  dg.add_argument("--samples-per-round", type=samples, default=None, help="new samples a round (required here or "
                  "in --config)")
  dg.add_argument("--first-round-samples", type=positive_int, default=None,
                  help="oracle samples of round 0 (default --samples-per-round)")
  dg.add_argument("--out", type=pathlib.Path, required=True, help="run directory, e.g. runs/NAME")
  add_config(dg, "DaggerConfig")
  dg.add_argument("--seed", type=seed, default=None, help="rooms and training seed, 0..2**63-1 (default 0)")
  dg.add_argument("--arch", choices=ARCHS, default=None,
                  help="the learner's network, as for train (default thesis); a recurrent or history learner flies "
                  "every DAgger flight with its own state")
  dg.add_argument("--epochs", type=positive_int, default=None, help="epochs a round (default 10)")
  dg.add_argument("--oracle", choices=ORACLES, default=None,
                  help="the expert: optimal (default: the optimal-path search, which knows where the platform is), "
                  "searching (knows only what the flight's camera has shown, and searches; round 0 flies it) or "
                  "teacher (a trained pilot, --teacher, that sees each state as the grey room would show it and "
                  "labels it with its command: for learning other looks; round 0 flies it)")
  dg.add_argument("--teacher", type=pathlib.Path, default=None, metavar="MODEL",
                  help="with --oracle teacher: the trained model that labels (e.g. tello_mj/models/tello-fisheye)")
  dg.add_argument("--init", type=pathlib.Path, default=None, metavar="MODEL",
                  help="a trained model's directory (e.g. tello_mj/models/tello-fisheye): round 0 trains from its "
                  "weights instead of fresh ones (the network fields must be the model's, or its filters wider)")
  add_workers_options(dg)
  add_appearance(dg, default=None)
  dg.set_defaults(run=_dagger)


def _trained_card(option: str, directory: pathlib.Path, part: str) -> tuple[dict, dict]:
  """(model.json, its `part` object) of the trained model that `option` names; CliError where there
  is none there (no readable model.json with that object, or no model.npz)."""
  try:
    card = json.loads((directory / "model.json").read_text())
    inner = card[part] if isinstance(card, dict) else None
  except (OSError, ValueError, KeyError):
    inner = None
  if not isinstance(inner, dict):
    raise CliError(f"{option} {directory}: no trained model there (no readable model.json)")
  if not (directory / "model.npz").is_file():
    raise CliError(f"{option} {directory}: no trained model there (no model.npz)")
  return card, inner


def _check_init(config) -> None:
  """CliError unless `init` holds a model of the network the config asks for (before any flight)."""
  card, arch = _trained_card("--init", pathlib.Path(config.init), "architecture")
  train = config.train
  theirs = {"arch": card.get("kind", "thesis"), "filters": tuple(arch.get("filters", ()))}
  ours = {"arch": train.arch, "filters": tuple(train.filters)}
  if train.arch == "recurrent":
    theirs["hidden"], ours["hidden"] = arch.get("hidden"), train.hidden
    theirs["prev_commands"], ours["prev_commands"] = arch.get("n_prev"), train.prev_commands
  wider = len(ours["filters"]) == len(theirs["filters"]) and all(
      a >= b for a, b in zip(ours["filters"], theirs["filters"]))
  for field, value in theirs.items():
    if value != ours[field] and not (field == "filters" and wider):
      shown = ",".join(map(str, value)) if isinstance(value, tuple) else value
      more = " (or, each, more: the model widened)" if field == "filters" else ""
      raise CliError(f"--init {config.init} is a model with {field} {shown}; give the same {field}{more}")


def _check_teacher(config) -> None:
  """CliError unless the teacher is a trained model of the camera asked for."""
  preset = _trained_card("--teacher", pathlib.Path(config.teacher), "camera")[1].get("preset")
  if preset != config.camera.preset:
    raise CliError(f"--teacher {config.teacher} was trained on the {preset!r} camera; give its camera "
                   f"(camera.preset {preset!r} in --config) or another teacher")


def _dagger(args: argparse.Namespace) -> None:
  from tello_mj.pipeline import dagger
  fields = config_fields(args, ("rounds", "samples_per_round", "first_round_samples", "seed", "oracle", "appearance"))
  fields |= {name: str(getattr(args, name)) for name in ("teacher", "init") if getattr(args, name) is not None}
  for option in ("rounds", "samples_per_round"):
    if option not in fields:
      raise CliError(f"the following arguments are required: --{option.replace('_', '-')} (or {option} in --config)")
  train = {name: getattr(args, name) for name in ("arch", "epochs", "seed") if getattr(args, name) is not None}
  if train:  # (--seed: the rooms' and the training's)
    if not isinstance(fields.get("train", {}), dict):
      raise CliError(f"field 'train' must be an object of TrainConfig fields, got {fields['train']!r}")
    fields["train"] = fields.get("train", {}) | train
  config = build_config(dagger.DaggerConfig, fields)
  if config.init is not None:
    _check_init(config)
  if config.teacher is not None:
    _check_teacher(config)
  runner = executor(args)
  writable_dir(args.out)
  gl.choose_backend()
  from tello_mj.pipeline.dataset import DatasetError
  from tello_mj.pipeline.progress import Progress
  from train_jax import train
  from train_jax.checkpoint import CheckpointError
  bars = {}

  def show(round_index, n_samples):  # one bar per round while its flights are made
    if round_index not in bars:
      for bar in bars.values():
        bar.close()
      bars.clear()
      total = sum(config.round_samples(i) for i in range(round_index + 1))
      bars[round_index] = Progress(total, f"round {round_index} flights", start=n_samples)
    else:
      bars[round_index].update(n_samples)

  try:
    state = dagger.run(config, args.out, train.dagger_learner(), workers=args.workers, progress=show,
                       log=lambda line: print(line, flush=True), executor=runner,
                       batch_flights=BATCH_FLIGHTS)
  except (DatasetError, CheckpointError) as e:
    raise CliError(str(e)) from None
  finally:
    for bar in bars.values():
      bar.close()
  last = state["rounds"][-1]
  print(f"{len(state['rounds'])} rounds, {last['samples']:,} labelled samples; last round: landed "
        f"{100 * last['outcomes']['landed_on_platform']:.1f}%, crashed {100 * last['outcomes']['crashed']:.1f}%")
  model = args.out / f"round_{last['round']}"
  print(f"curve: {args.out / 'dagger.json'}, {args.out / 'dagger.png'}; model: {model}")
