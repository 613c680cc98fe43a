"""`tello-mj fly`: one flight as a video, or a trained model on a real Tello."""

import argparse
import pathlib
import sys

from tello_mj.cli.common import (
  MAX_FPS,
  CliError,
  bounded_int,
  load_policy,
  non_negative_int,
  parent_dir,
  policy_options,
  port,
  port_or_zero,
  positive_int,
  writable_dir,
)
from tello_mj.sim import gl


def add(commands) -> None:
  fl = commands.add_parser("fly", help="one test flight as a video (velocity implementation)",
                           description="Flies test flight --flight of --seed as `eval` would, with "
                           "the velocity implementation, and writes an mp4 of the drone camera "
                           "beside a top-down map, plus the command log (.log).")
  policy_options(fl)
  fl.add_argument("--flight", type=non_negative_int, default=0,
                  help="which test flight of --seed (default 0)")
  fl.add_argument("--fps", type=bounded_int(1, MAX_FPS), default=30,
                  help="video frames per second, 1..240 (default 30)")
  fl.add_argument("--out", type=pathlib.Path, default=pathlib.Path("flight.mp4"), help="video (.mp4)")
  real = fl.add_argument_group("a real Tello (docs/real-tello.md: read the safety notes first)")
  real.add_argument("--real", action="store_true",
                    help="fly a real Tello (or `tello-mj serve`) over the SDK instead of the simulator")
  real.add_argument("--tello-ip", default=None, help="drone address (default with --real: 192.168.10.1)")
  real.add_argument("--tello-port", type=port, default=8889, help="drone command port (default 8889)")
  real.add_argument("--video-port", type=port, default=11111, help="local video port (default 11111)")
  real.add_argument("--local-port", type=port_or_zero, default=0,
                    help="local port for replies (default 0: any free one; 8889 as DJITelloPy uses)")
  real.add_argument("--max-commands", type=positive_int, default=100, help="command limit (default 100)")
  real.add_argument("--battery-floor", type=non_negative_int, default=20,
                    help="no takeoff below, land at this battery %% (default 20)")
  real.add_argument("--allow-camera-mismatch", action="store_true",
                    help="fly a model trained on another camera than the Tello's (front)")
  fl.set_defaults(run=_fly)


def _fly(args: argparse.Namespace) -> None:
  if args.real:
    return _fly_real(args)
  if args.tello_ip is not None:
    raise CliError("--tello-ip needs --real (without it, fly flies the simulator)")
  if args.out.suffix.lower() != ".mp4":
    raise CliError(f"--out {args.out}: the video must be an .mp4 file")
  if args.out.is_dir():
    raise CliError(f"--out {args.out} is a directory; give the video's file name, e.g. {args.out / 'flight.mp4'}")
  writable_dir(parent_dir(args.out))
  if args.out.exists():
    print(f"note: overwriting {args.out} (and {args.out.with_suffix('.log')})", file=sys.stderr, flush=True)
  gl.choose_backend()
  policy, camera, _ = load_policy(args)
  from tello_mj.pipeline import evaluate, files, video
  config = evaluate.EvalConfig(flights=args.flight + 1, seed=args.seed, camera=camera)
  record = video.fly_video(config, policy, args.flight, args.out, fps=args.fps)
  log = args.out.with_suffix(".log")
  files.write_text(log, "\n".join(record["log"]) + f"\noutcome: {record['outcome']}\n")
  print("\n".join(record["log"]))
  print(f"{record['outcome'].replace('_', ' ')} after {record['flight_length']} commands "
        f"(optimal {record['bfs_length']}), end {record['end_distance']:.2f} m from the platform centre")
  print(f"video: {args.out} ({record['frames']} frames at {args.fps} fps); log: {log}")


def _fly_real(args: argparse.Namespace) -> None:
  from tello_mj.sdk import client, realfly
  if args.policy != "model":
    raise CliError("--real flies trained models only (--policy model)")
  if not (args.model / "model.json").exists():
    raise CliError(f"--model {args.model}: no model.json there")
  from train_jax import checkpoint
  from train_jax.policy import Policy
  try:
    policy = Policy(args.model)
  except checkpoint.CheckpointError as e:
    raise CliError(str(e)) from None
  preset = policy.card.get("camera", {}).get("preset")
  if preset != "front" and not args.allow_camera_mismatch:
    raise CliError(f"--model {args.model} was trained on the {preset!r} camera; a real Tello has the "
                   "'front' one (82.6 deg). Train on --camera front, or pass --allow-camera-mismatch")
  ip = args.tello_ip or client.REAL_TELLO_IP
  config = realfly.RealFlightConfig(address=(ip, args.tello_port), video_port=args.video_port,
                                    local_port=args.local_port, max_commands=args.max_commands,
                                    battery_floor=args.battery_floor)
  print(f"flying {args.model} on the Tello at {ip}:{args.tello_port}", flush=True)
  kill = realfly.KillSwitch(config.address, log=lambda line: print(line, flush=True))
  try:
    result = realfly.fly(policy, policy.image_shape, config, kill,
                         log=lambda line: print(line, flush=True))
  finally:
    kill.close()
  print(f"done: {result['commands']} commands, {'landed' if result['landed'] else 'NOT landed'} "
        f"({result['reason']})", flush=True)
  if result["reason"].startswith("an error"):
    raise CliError(result["reason"])
