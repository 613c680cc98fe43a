"""The `tello-mj` command line: one module per subcommand, its arguments beside its handler.
Errors a user can fix become one line on stderr and exit code 2."""

import signal
import sys
import threading

from tello_mj.cli import collect, dagger, evaluate, fly, gen_scene, serve, train
from tello_mj.cli.common import CliError, Parser
from tello_mj.models import SHIPPED_MODEL  # noqa: F401 (public)
from tello_mj.pipeline import progress
from tello_mj.pipeline.progress import clear
from tello_mj.sim import gl

SUBCOMMANDS = (gen_scene, collect, train, evaluate, fly, dagger, serve)


def parser() -> Parser:
  p = Parser(prog="tello-mj", description="MuJoCo simulator of the DJI Tello and its "
             "vision-based landing pipeline.")
  commands = p.add_subparsers(dest="command", required=True, parser_class=Parser)
  for module in SUBCOMMANDS:
    module.add(commands)
  return p


def main(argv: list[str] | None = None) -> int:
  """Runs a command: 0 when done, 2 for an error a user can fix, 130 when interrupted (Ctrl-C)."""
  previous = signal.signal(signal.SIGINT, progress.interrupt) if _main_thread() else None
  try:
    args = parser().parse_args(argv)
    args.run(args)
  except KeyboardInterrupt:
    print(f"{clear(sys.stderr)}tello-mj: interrupted (collect and dagger go on from there when rerun, "
          "train with --resume)", file=sys.stderr)
    return 130
  except CliError as e:
    print(f"{clear(sys.stderr)}error: {e}", file=sys.stderr)
    return 2
  except (gl.GLUnavailable, ValueError, RuntimeError, OSError) as e:
    print(f"{clear(sys.stderr)}tello-mj: error: {e}", file=sys.stderr)
    return 2
  finally:
    if previous is not None:
      signal.signal(signal.SIGINT, previous)
    progress.reset_interrupt()
  return 0


def _main_thread() -> bool:
  return threading.current_thread() is threading.main_thread()
