"""What every subcommand shares: one-line errors, argument types, output checks, policy loading."""

import argparse
import math
import os
import pathlib
import sys

from tello_mj.pipeline import cluster, parallel

# camera.PRESETS + FISHEYES, named without importing MuJoCo
PRESET_NAMES = ("front", "bottom", "diagonal", "half", "fisheye", "fisheye-true")
MODELS = pathlib.Path(__file__).resolve().parent.parent / "models"
SHIPPED_MODEL = MODELS / "tello-fisheye"  # the default pilot (the recurrent one)
THESIS_MODEL = MODELS / "tello-fisheye-thesis"  # the thesis network, shipped beside it for the reproduction table
POLICIES = ("model", "oracle", "random")
MAX_SEED = 2**63 - 1  # every command: seeds are 0..2**63-1 (they are stored as int64)
MAX_SAMPLES = 100_000_000  # ~800 GB of images: far past any study, short of a typo
MAX_FPS = 240
APPEARANCES = ("default", "random", "heldout", "mixed", "darkfloor", "varied")  # appearance.MODES, without MuJoCo
INPUT_NORMS = ("none", "local", "lowpass", "exposure", "equalize")  # train_jax.contrast.NORMS, without JAX/MuJoCo
BLUR_ON = ("all", "looks")  # train_jax.augment.BLUR_ON, likewise


def add_appearance(parser, what: str = "the rooms") -> None:
  parser.add_argument("--appearance", choices=APPEARANCES, default="default",
                      help=f"how {what} look: default (the grey room), random (textures, colours, lights and "
                      "camera effects drawn per room, for training), heldout (looks random never draws), "
                      "mixed (each room default or random, half each), darkfloor (random, half the rooms' floors "
                      "painted darker than random or heldout paints one; for training) or varied (random, its "
                      "textures from a bank five times as wide; for training)")


LOOK_PARTS = ("surfaces", "lights", "effects", "jitter", "tone", "blur", "noise", "jpeg")  # appearance.PARTS


def look_parts(text: str) -> tuple:
  """--without: a comma-separated list of a look's parts, e.g. jitter,effects."""
  parts = tuple(p for p in text.split(",") if p)
  unknown = [p for p in parts if p not in LOOK_PARTS]
  if unknown or not parts:
    raise argparse.ArgumentTypeError(f"expected some of {','.join(LOOK_PARTS)}, got {text!r}")
  return parts


class CliError(Exception):
  """A problem the user can fix; printed as one line."""


class Parser(argparse.ArgumentParser):
  def error(self, message: str):  # one line, not usage + message
    raise CliError(f"{self.prog}: {message}")


def non_negative_int(text: str) -> int:
  try:
    value = int(text)
  except ValueError:
    raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
  if value < 0:
    raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
  return value


def positive_int(text: str) -> int:
  value = non_negative_int(text)
  if value == 0:
    raise argparse.ArgumentTypeError("must be >= 1, got 0")
  return value


def bounded_int(low: int, high: int):
  """An argument type: an integer in low..high."""
  def parse(text: str) -> int:
    try:
      value = int(text)
    except ValueError:
      raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if not low <= value <= high:
      raise argparse.ArgumentTypeError(f"must be in {low:,}..{high:,}, got {value:,}")
    return value
  return parse


seed = bounded_int(0, MAX_SEED)
port = bounded_int(1, 65535)
port_or_zero = bounded_int(0, 65535)
samples = bounded_int(1, MAX_SAMPLES)


def non_negative_float(text: str) -> float:
  try:
    value = float(text)
  except ValueError:
    raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
  if not math.isfinite(value) or value < 0:
    raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
  return value


def positive_float(text: str) -> float:
  value = non_negative_float(text)
  if value == 0:
    raise argparse.ArgumentTypeError("must be above 0, got 0")
  return value


def add_lr(parser) -> None:
  """--lr: Adam's step size (train, dagger)."""
  parser.add_argument("--lr", type=positive_float, default=1e-3,
                      help="Adam's step size (default 0.001; smaller, e.g. 0.0001, keeps more of a model that "
                      "training starts from)")


def add_l2(parser) -> None:
  """--l2: the weight of the kernels' squared sum in the loss (train, dagger)."""
  parser.add_argument("--l2", type=non_negative_float, default=0.005,
                      help="weight of the convolution, input and output kernels' squared sum in the loss "
                      "(default 0.005, the thesis's; smaller lets the network fit more)")


def goal_radius(text: str) -> float:
  """--goal-radius (m): above 0, at most the platform's half-width (0.30)."""
  value = non_negative_float(text)
  if not 0 < value <= 0.30:
    raise argparse.ArgumentTypeError(f"must be above 0 and at most 0.30 m (the platform's half-width), got {text}")
  return value


def add_workers_options(parser) -> None:
  """--workers, --executor and --ray-address (collect, eval, dagger)."""
  parser.add_argument("--workers", type=positive_int, default=1,
                      help="worker processes (default 1): at most the cores here; with --executor ray, Ray actors "
                      "of one CPU each, anywhere in the cluster")
  parser.add_argument("--executor", choices=parallel.EXECUTORS, default="local",
                      help="local: processes of this machine (default); ray: actors of a Ray cluster "
                      f"({cluster.INSTALL})")
  parser.add_argument("--ray-address", default=None,
                      help="the Ray cluster to join (default: RAY_ADDRESS, else a Ray instance started here)")


def executor(args):
  """The parallel.Executor the options name. Local workers are capped at the cores (more only share them:
  each holds a GL context, and for a model its JAX runtime); Ray must be installed."""
  if args.executor == "local":
    if args.ray_address is not None:
      raise CliError("--ray-address needs --executor ray")
    cores = os.cpu_count() or 1
    if args.workers > cores:
      print(f"note: --workers {args.workers} is more than the {cores} cores here; using {cores}",
            file=sys.stderr, flush=True)
      args.workers = cores
    return parallel.LOCAL
  try:
    cluster.require()
  except cluster.MissingRay as e:
    raise CliError(str(e)) from None
  return parallel.Executor("ray", args.ray_address)


def writable_dir(path: pathlib.Path, option: str = "--out") -> pathlib.Path:
  try:
    path.mkdir(parents=True, exist_ok=True)
    probe = path / ".write-test"
    probe.write_bytes(b"")
    probe.unlink()
  except OSError as e:
    raise CliError(f"cannot write to {option} {path}: {e.strerror or e}") from None
  return path


def parent_dir(path: pathlib.Path) -> pathlib.Path:
  """The directory a file argument will be written in ('.' for a bare name)."""
  return path.parent if str(path.parent) else pathlib.Path(".")


def policy_options(p: argparse.ArgumentParser) -> None:
  p.add_argument("--model", type=pathlib.Path, default=SHIPPED_MODEL,
                 help="trained run directory (default: the shipped tello-fisheye model)")
  p.add_argument("--policy", choices=POLICIES, default="model",
                 help="model (default), oracle (the optimal-path search) or random")
  p.add_argument("--camera", choices=PRESET_NAMES, default=None,
                 help="camera preset (default: the model's; fisheye for oracle/random)")
  p.add_argument("--seed", type=seed, default=0, help="test-scene seed, 0..2**63-1 (default 0)")


def load_policy(args: argparse.Namespace):
  """(picklable policy, CameraConfig, description), checked here before any flight. A model is
  read once; worker processes get copies with its weights."""
  from tello_mj.pipeline import flight
  from tello_mj.sim.config import CameraConfig
  if args.policy == "oracle":
    return flight.OraclePolicy(), CameraConfig(preset=args.camera or "fisheye"), "oracle"
  if args.policy == "random":
    return flight.RandomPolicy(args.seed), CameraConfig(preset=args.camera or "fisheye"), "random"
  from train_jax import checkpoint
  from train_jax.policy import ModelPolicy
  if not (args.model / "model.json").exists():
    hint = (" (the shipped model is missing: reinstall tello-mj, or pass --model runs/NAME)"
            if args.model == SHIPPED_MODEL else "")
    raise CliError(f"--model {args.model}: no model.json there{hint}")
  try:
    policy = ModelPolicy(args.model, camera=args.camera)
  except checkpoint.CheckpointError as e:  # its message names the directory
    raise CliError(str(e)) from None
  except (OSError, KeyError, TypeError, ValueError) as e:
    raise CliError(f"--model {args.model}: not a usable model ({e})") from None
  name = "shipped tello-fisheye" if args.model == SHIPPED_MODEL else str(args.model)
  return policy, policy.camera, name  # render what the model was trained on


def add_network_options(parser, arch_help: str) -> None:
  """--arch and each network's own settings, as train.TrainConfig takes them (train, dagger)."""
  parser.add_argument("--arch", choices=("thesis", "recurrent", "history"), default="thesis", help=arch_help)
  parser.add_argument("--hidden", type=positive_int, default=64,
                      help="GRU state size for --arch recurrent (default 64)")
  parser.add_argument("--prev-commands", type=int, choices=(0, 2), default=2,
                      help="previous commands in the input of --arch recurrent: 2 (default, as the thesis "
                      "network) or 0 (its memory only)")
  parser.add_argument("--history", type=positive_int, default=8,
                      help="previous commands the network sees, for --arch history (default 8; the thesis: 2)")
  parser.add_argument("--frames", type=positive_int, default=1,
                      help="stacked images (this one and the ones before), for --arch history (default 1)")
  parser.add_argument("--augment", action="store_true",
                      help="draw another exposure, gamma, black and white level and sensor noise for every "
                      "training image (one for every flight with --arch recurrent; no rendering cost)")
  parser.add_argument("--augment-blur", type=non_negative_float, default=0.0, metavar="SIGMA",
                      help="with --augment: also blur every training image (every flight with --arch recurrent) "
                      "by a Gaussian of sigma drawn in [0, SIGMA] pixels (default 0: no blur; random looks "
                      "draw up to 0.8 px)")
  parser.add_argument("--augment-blur-on", choices=BLUR_ON, default="all",
                      help="with --augment-blur and --arch recurrent: blur all flights (default), or only the "
                      "drawn looks' flights, their grey twins (dagger --twins) staying sharp as the grey room is")
  parser.add_argument("--filters", type=filter_counts, default=(8, 16, 8, 32),
                      help="filters of the image encoder's four convolutions, comma-separated (default 8,16,8,32: "
                      "the thesis network's); every --arch")
  parser.add_argument("--input-norm", choices=INPUT_NORMS, default="none",
                      help="--arch recurrent: none (default: the frames as the camera gives them), local (each "
                      "pixel against its neighbourhood's mean and spread: it takes out what lights and tints "
                      "change slowly across the image), lowpass (a fixed Gaussian blur: it hides the finest "
                      "scales, where camera blur, noise and compression act), exposure (a fixed auto-exposure: "
                      "each frame scaled to a mean of mid-grey) or equalize (each frame's histogram equalised: its "
                      "grey levels spread over 0..255), train_jax/contrast.py, before the encoder")
  parser.add_argument("--consistency", type=non_negative_float, default=0.0, metavar="WEIGHT",
                      help="--arch recurrent on flights with their grey twins (dagger --twins): add WEIGHT times "
                      "the KL divergence from each twin's commands to its flight's, so every look learns to act "
                      "as the grey room does (default 0: none)")


def filter_counts(text: str) -> tuple:
  """--filters: four positive counts, e.g. 16,32,16,32."""
  try:
    counts = tuple(int(v) for v in text.split(","))
  except ValueError:
    counts = ()
  if len(counts) != 4 or min(counts) <= 0:
    raise argparse.ArgumentTypeError(f"expected four positive counts such as 8,16,8,32, got {text!r}")
  return counts


def check_network_options(args: argparse.Namespace) -> None:
  if args.augment_blur and not args.augment:
    raise CliError("--augment-blur needs --augment")
  if args.augment_blur_on == "looks" and not (args.augment_blur and args.arch == "recurrent"):
    raise CliError("--augment-blur-on looks needs --augment-blur and --arch recurrent")
  if args.consistency and args.arch != "recurrent":
    raise CliError("--consistency needs --arch recurrent")
  if args.input_norm != "none" and args.arch != "recurrent":
    raise CliError("--input-norm needs --arch recurrent")
  if args.history < 2:
    raise CliError(f"--history must be at least 2 commands, got {args.history}")
