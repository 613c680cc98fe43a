"""The `tello-mj` command line: one module per subcommand, its arguments beside its handler.
Errors a user can fix become one line on stderr and exit code 2."""

import sys

from tello_mj.cli import collect, dagger, evaluate, fly, gen_scene, serve, train
from tello_mj.cli.common import CliError, Parser
from tello_mj.models import SHIPPED_MODEL  # noqa: F401 (public)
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
  try:
    args = parser().parse_args(argv)
    args.run(args)
  except CliError as e:
    print(f"{clear(sys.stderr)}error: {e}", file=sys.stderr)
    return 2
  except (gl.GLUnavailable, ValueError, RuntimeError, OSError) as e:
    print(f"{clear(sys.stderr)}tello-mj: error: {e}", file=sys.stderr)
    return 2
  return 0
