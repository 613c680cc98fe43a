"""`tello-mj dagger`: dAgger rounds."""

import argparse
import json
import pathlib

from tello_mj.cli.common import (
  PRESET_NAMES,
  CliError,
  add_appearance,
  add_l2,
  add_lr,
  add_network_options,
  add_workers_options,
  check_network_options,
  executor,
  positive_int,
  samples,
  seed,
  writable_dir,
)
from tello_mj.sim import gl

ORACLES = ("optimal", "searching", "teacher")  # tello_mj.pipeline.dagger.ORACLES (imported only to run)
SEARCHING_PRESETS = ("fisheye", "front", "diagonal", "bottom")  # the single pinhole views it sees with


def add(commands) -> None:
  dg = commands.add_parser("dagger", help="DAgger: fly the model, label with the oracle, retrain",
                           description="Round 0 collects oracle flights and trains; each later round "
                           "flies the current model (the oracle acting with probability beta^round), "
                           "labels every visited state with the oracle's optimal set, appends it and "
                           "retrains from the last weights. Rerun the same command to resume.")
  dg.add_argument("--rounds", type=positive_int, required=True, help="rounds, round 0 included")
  dg.add_argument("--samples-per-round", type=samples, required=True, help="new samples a round")
  dg.add_argument("--first-round-samples", type=positive_int, default=None,
                  help="oracle samples of round 0 (default --samples-per-round)")
  dg.add_argument("--out", type=pathlib.Path, required=True, help="run directory, e.g. runs/NAME")
  dg.add_argument("--seed", type=seed, default=0, help="rooms and training seed, 0..2**63-1")
  dg.add_argument("--beta", type=float, default=0.5, help="oracle share base: beta^round (default 0.5)")
  dg.add_argument("--target", choices=("label", "set"), default="set", help="training target (set)")
  dg.add_argument("--epochs", type=positive_int, default=10, help="epochs a round (default 10)")
  dg.add_argument("--patience", type=positive_int, default=10, help="early-stopping patience")
  dg.add_argument("--eval-flights", type=positive_int, default=200,
                  help="test flights after each round (default 200, seed 0 as eval)")
  add_network_options(dg, "the learner's network, as for train (default thesis); a recurrent or history "
                      "learner flies every DAgger flight with its own state")
  dg.add_argument("--camera", choices=PRESET_NAMES, default="fisheye", help="camera preset")
  dg.add_argument("--oracle", choices=ORACLES, default="optimal",
                  help="the expert: optimal (the optimal-path search, which knows where the platform is) or "
                  "searching (knows only what the flight's camera has shown, and searches; round 0 flies it; "
                  "single-view presets: fisheye, front, diagonal, bottom) or teacher (a trained pilot, --teacher, "
                  "that sees each state as the grey room would show it and labels it with its command: for learning "
                  "other looks, --appearance; round 0 flies it)")
  dg.add_argument("--teacher", type=pathlib.Path, default=None, metavar="MODEL",
                  help="with --oracle teacher: the trained model that labels (e.g. tello_mj/models/tello-fisheye, "
                  "trained on --camera)")
  dg.add_argument("--twins", action="store_true",
                  help="with --oracle teacher: write every flight twice, the second time with the teacher's "
                  "grey-room frames of the same states (same labels), so the learner keeps flying the grey room "
                  "as the teacher does; they count in the sample budget")
  dg.add_argument("--init", type=pathlib.Path, default=None, metavar="MODEL",
                  help="a trained model's directory (e.g. tello_mj/models/tello-fisheye): round 0 trains from its "
                  "weights instead of fresh ones (give the network options it was trained with: --arch, --hidden, "
                  "--prev-commands, --filters; or more --filters: the model widened, its new channels starting "
                  "silent, so round 0 starts from the same commands)")
  dg.add_argument("--init-flies", action="store_true",
                  help="with --init: round 0 flies that model (the oracle acting with probability --beta, round r's "
                  "flights beta^(r+1)) instead of collecting oracle flights: DAgger continued from it")
  add_lr(dg)
  add_l2(dg)
  add_workers_options(dg)
  add_appearance(dg)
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


def _check_init(args: argparse.Namespace) -> None:
  """CliError unless --init holds a model of the network the options ask for (before any flight)."""
  card, arch = _trained_card("--init", args.init, "architecture")
  theirs = {"--arch": card.get("kind", "thesis"), "--filters": tuple(arch.get("filters", ()))}
  ours = {"--arch": args.arch, "--filters": tuple(args.filters)}
  if args.arch == "recurrent":
    theirs["--hidden"], ours["--hidden"] = arch.get("hidden"), args.hidden
    theirs["--prev-commands"], ours["--prev-commands"] = arch.get("n_prev"), args.prev_commands
  wider = len(ours["--filters"]) == len(theirs["--filters"]) and all(
      a >= b for a, b in zip(ours["--filters"], theirs["--filters"]))
  for option, value in theirs.items():
    if value != ours[option] and not (option == "--filters" and wider):
      shown = ",".join(map(str, value)) if isinstance(value, tuple) else value
      more = " (or, each, more: the model widened)" if option == "--filters" else ""
      raise CliError(f"--init {args.init} is a model with {option} {shown}; give the same {option}{more}")


def _check_teacher(args: argparse.Namespace) -> None:
  """CliError unless --oracle teacher comes with --teacher, a trained model of the camera asked for."""
  if (args.oracle == "teacher") != (args.teacher is not None):
    raise CliError("--oracle teacher needs --teacher MODEL (the trained model that labels), and --teacher needs it")
  if args.twins and args.teacher is None:
    raise CliError("--twins needs --oracle teacher (its grey-room frames)")
  if args.consistency and not args.twins:
    raise CliError("--consistency needs --twins (the flights' grey twins it compares them with)")
  if args.augment_blur_on == "looks" and not args.twins:
    raise CliError("--augment-blur-on looks needs --twins (the grey twins it keeps sharp)")
  if args.teacher is None:
    return
  preset = _trained_card("--teacher", args.teacher, "camera")[1].get("preset")
  if preset != args.camera:
    raise CliError(f"--teacher {args.teacher} was trained on the {preset!r} camera; give --camera {preset} "
                   "or another teacher")


def _dagger(args: argparse.Namespace) -> None:
  if not 0.0 <= args.beta <= 1.0:
    raise CliError(f"--beta must be in [0, 1], got {args.beta}")
  check_network_options(args)
  if args.oracle == "searching" and args.camera not in SEARCHING_PRESETS:
    raise CliError(f"--oracle searching sees with a single pinhole view: --camera {' or '.join(SEARCHING_PRESETS)}, "
                   f"not {args.camera}")
  if args.init_flies and args.init is None:
    raise CliError("--init-flies needs --init (the model that flies round 0)")
  if args.init is not None:
    _check_init(args)
  _check_teacher(args)
  runner = executor(args)
  writable_dir(args.out)
  gl.choose_backend()
  from tello_mj.pipeline import dagger
  from tello_mj.pipeline.dataset import DatasetError
  from tello_mj.sim.config import CameraConfig
  from train_jax import train
  from train_jax.checkpoint import CheckpointError
  config = dagger.DaggerConfig(rounds=args.rounds, samples_per_round=args.samples_per_round,
                               first_round_samples=args.first_round_samples, seed=args.seed, beta=args.beta,
                               target=args.target, epochs=args.epochs,
                               patience=args.patience, eval_flights=args.eval_flights, arch=args.arch,
                               hidden=args.hidden, history=args.history, frames=args.frames,
                               appearance=args.appearance, prev_commands=args.prev_commands,
                               augment=args.augment, augment_blur=args.augment_blur,
                               augment_blur_on=args.augment_blur_on, filters=args.filters,
                               oracle=args.oracle, teacher=None if args.teacher is None else str(args.teacher),
                               twins=args.twins, consistency=args.consistency,
                               init=None if args.init is None else str(args.init), init_flies=args.init_flies,
                               lr=args.lr, l2=args.l2, input_norm=args.input_norm,
                               camera=CameraConfig(preset=args.camera))
  from tello_mj.pipeline.progress import Progress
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
                       log=lambda line: print(line, flush=True), executor=runner)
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
