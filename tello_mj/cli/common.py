"""What every subcommand shares: one-line errors, argument types, output checks, policy loading."""

import argparse
import math
import os
import pathlib
import sys

from tello_mj.choices import APPEARANCES
from tello_mj.models import SHIPPED_MODEL
from tello_mj.pipeline import cluster, parallel

# camera.PRESETS + FISHEYES, named without importing MuJoCo
PRESET_NAMES = ("front", "bottom", "diagonal", "half", "fisheye", "fisheye-true")
POLICIES = ("model", "oracle", "random")
MAX_SEED = 2**63 - 1  # every command: seeds are 0..2**63-1 (they are stored as int64)
MAX_SAMPLES = 100_000_000  # ~800 GB of images: far past any study, short of a typo
MAX_FPS = 240


def add_appearance(parser, what: str = "the rooms", default: str | None = "default") -> None:
  parser.add_argument("--appearance", choices=APPEARANCES, default=default,
                      help=f"how {what} look: default (the grey room), random (textures, colours, lights and "
                      "camera effects drawn per room, for training), heldout (looks random never draws) or "
                      "mixed (each room default or random, half each)")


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


BATCH_FLIGHTS = 8  # flights a worker flies side by side (docs/benchmarks.md, "Flights in lockstep")


def add_batch_flights(parser) -> None:
  """--batch-flights (eval; dagger flies BATCH_FLIGHTS side by side: its oracle's labels, not the
  model, take its flights' time, so N changes little there, docs/decisions.md)."""
  parser.add_argument("--batch-flights", type=bounded_int(1, 256), default=BATCH_FLIGHTS, metavar="N",
                      help=f"flights each local worker flies side by side, a model asked once a step for all of "
                      f"them (default {BATCH_FLIGHTS}; 1: one at a time). The flights are the same for any N; Ray "
                      "actors fly one at a time")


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


def add_config(parser, name: str) -> None:
  """--config: a file of `name`'s fields (train, dagger)."""
  parser.add_argument("--config", type=pathlib.Path, default=None, metavar="FILE",
                      help=f"a JSON or TOML file of {name} fields (docs/cli.md lists them), or a run's own record "
                      "(model.json, dagger.json) to repeat it; the options given here override it")


def config_fields(args: argparse.Namespace, options: tuple) -> dict:
  """The fields of --config's file, the `options` given on the command line (not None) over them."""
  from tello_mj.pipeline import configs
  try:
    fields = configs.read(args.config) if args.config is not None else {}
  except configs.ConfigError as e:
    raise CliError(str(e)) from None
  return fields | {name: getattr(args, name) for name in options if getattr(args, name) is not None}


def build_config(cls, fields: dict):
  """cls from `fields` (configs.build); a field or rule it refuses as one line."""
  from tello_mj.pipeline import configs
  try:
    return configs.build(cls, fields)
  except configs.ConfigError as e:
    raise CliError(str(e)) from None
