"""`tello-mj serve`: the simulator behind the Tello SDK's UDP protocol."""

import argparse
import pathlib

from tello_mj.cli.common import PRESET_NAMES, CliError, parent_dir, port, writable_dir
from tello_mj.sim import gl


def add(commands) -> None:
  sv = commands.add_parser("serve", help="the simulator behind the Tello SDK's UDP protocol",
                           description="Answers Tello SDK 2.0 commands on UDP, sends state packets "
                           "at 10 Hz to the client's port 8890 and, after streamon, MJPEG video to "
                           "its port 11111. DJITelloPy on the same host: see docs/djitellopy.md.")
  sv.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
  sv.add_argument("--port", type=port, default=8889,
                  help="command port (default 8889; use e.g. 9889 for a client on the same host)")
  sv.add_argument("--scene", default="0", help="scene seed (as gen-scene --seed) or a gen-scene "
                  "directory (default 0)")
  sv.add_argument("--velocity", action="store_true",
                  help="velocity implementation: moves take real time and reply ok when done")
  sv.add_argument("--camera", choices=PRESET_NAMES, default="front",
                  help="camera preset (default front, the real Tello's)")
  sv.add_argument("--record", type=pathlib.Path, default=None, help="mp4 of what the camera saw")
  sv.add_argument("--state-port", type=port, default=8890, help="client port for state (8890)")
  sv.add_argument("--video-port", type=port, default=11111, help="client port for video (11111)")
  sv.add_argument("--verbose", action="store_true", help="print every command and reply")
  sv.set_defaults(run=_serve)


def _serve(args: argparse.Namespace) -> None:
  import signal
  import threading
  if args.record is not None:
    if args.record.suffix.lower() != ".mp4":
      raise CliError(f"--record {args.record}: the video must be an .mp4 file")
    writable_dir(parent_dir(args.record), option="--record")
  gl.choose_backend()
  from tello_mj.sdk import server
  session, camera, described = server.make_session(args.scene, args.velocity, args.camera)
  config = server.ServerConfig(host=args.host, port=args.port, state_port=args.state_port,
                               video_port=args.video_port, record=args.record, verbose=args.verbose)
  stop = threading.Event()
  for sig in (signal.SIGTERM, signal.SIGINT):  # a clean stop: the --record video is closed
    signal.signal(sig, lambda *_: stop.set())
  with camera, server.Server(session, config, camera) as srv:
    host, port = srv.address
    print(f"simulated Tello on udp {host}:{port} ({described}, "
          f"{'velocity' if args.velocity else 'simple'} implementation, camera {args.camera}); "
          f"state to the client's port {args.state_port}, video to {args.video_port}; Ctrl-C stops",
          flush=True)
    if host not in ("127.0.0.1", "localhost"):
      print(f"note: bound to {host}, not loopback: other machines can fly this drone", flush=True)
    try:
      srv.serve(stop)
    except KeyboardInterrupt:
      pass
  print(f"stopped after {srv.datagrams:,} datagrams and {srv.state_packets:,} state packets")
