"""`tello-mj gen-scene`: generate a random room and its previews."""

import argparse
import pathlib

from tello_mj.cli.common import PRESET_NAMES, CliError, add_appearance, non_negative_int, seed, writable_dir
from tello_mj.sim import gl


def add(commands) -> None:
  gen = commands.add_parser("gen-scene", help="generate a random room and its previews",
                            description="Writes scene.xml, scene.json, top.png and view.png.")
  gen.add_argument("--seed", type=seed, required=True, help="scene seed, 0..2**63-1")
  gen.add_argument("--obstacles", type=non_negative_int, default=None,
                   help="obstacle count 0..10 (default: random)")
  gen.add_argument("--camera", choices=PRESET_NAMES, default="fisheye",
                   help="camera preset for view.png (default: fisheye)")
  gen.add_argument("--out", type=pathlib.Path, required=True, help="output directory")
  add_appearance(gen, "the room")
  gen.set_defaults(run=_gen_scene)


def _gen_scene(args: argparse.Namespace) -> None:
  from tello_mj.sim.config import RoomConfig
  room = RoomConfig()
  if args.obstacles is not None and args.obstacles > room.max_obstacles:
    raise CliError(f"--obstacles must be in 0..{room.max_obstacles}, got {args.obstacles}")
  out = writable_dir(args.out)
  gl.choose_backend()
  from tello_mj.sim import preview  # imports MuJoCo, so only after the GL choice
  files = preview.write_scene(args.seed, args.obstacles, args.camera, out, room, appearance=args.appearance)
  for name in files:
    print(out / name)
