"""The `tello-mj` command line. Errors become one line on stderr and exit code 2."""

import argparse
import pathlib
import sys

from tello_mj import gl

PRESET_NAMES = ("front", "bottom", "diagonal", "half", "fisheye")  # camera.PRESETS, without MuJoCo


class CliError(Exception):
  """A problem the user can fix; printed as one line."""


class _Parser(argparse.ArgumentParser):
  def error(self, message: str):  # one line, not usage + message
    raise CliError(f"{self.prog}: {message}")


def _non_negative_int(text: str) -> int:
  try:
    value = int(text)
  except ValueError:
    raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
  if value < 0:
    raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
  return value


def _writable_dir(path: pathlib.Path) -> pathlib.Path:
  try:
    path.mkdir(parents=True, exist_ok=True)
    probe = path / ".write-test"
    probe.write_bytes(b"")
    probe.unlink()
  except OSError as e:
    raise CliError(f"cannot write to --out {path}: {e.strerror or e}") from None
  return path


def _parser() -> argparse.ArgumentParser:
  parser = _Parser(prog="tello-mj", description="MuJoCo simulator of the DJI Tello and its "
                   "vision-based landing pipeline.")
  commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
  gen = commands.add_parser("gen-scene", help="generate a random room and its previews",
                            description="Writes scene.xml, scene.json, top.png and view.png.")
  gen.add_argument("--seed", type=_non_negative_int, required=True, help="scene seed (>= 0)")
  gen.add_argument("--obstacles", type=_non_negative_int, default=None,
                   help="obstacle count 0..10 (default: random)")
  gen.add_argument("--camera", choices=PRESET_NAMES, default="fisheye",
                   help="camera preset for view.png (default: fisheye)")
  gen.add_argument("--out", type=pathlib.Path, required=True, help="output directory")
  gen.set_defaults(run=_gen_scene)
  return parser


def _gen_scene(args: argparse.Namespace) -> None:
  from tello_mj.config import RoomConfig
  room = RoomConfig()
  if args.obstacles is not None and args.obstacles > room.max_obstacles:
    raise CliError(f"--obstacles must be in 0..{room.max_obstacles}, got {args.obstacles}")
  out = _writable_dir(args.out)
  gl.choose_backend()
  from tello_mj import preview  # imports MuJoCo, so only after the GL choice
  files = preview.write_scene(args.seed, args.obstacles, args.camera, out, room)
  for name in files:
    print(out / name)


def main(argv: list[str] | None = None) -> int:
  try:
    args = _parser().parse_args(argv)
    args.run(args)
  except CliError as e:
    print(f"error: {e}", file=sys.stderr)
    return 2
  except (gl.GLUnavailable, ValueError, RuntimeError, OSError) as e:
    print(f"tello-mj: error: {e}", file=sys.stderr)
    return 2
  return 0


if __name__ == "__main__":
  sys.exit(main())
