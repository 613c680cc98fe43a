"""The `tello-mj` command line. Errors become one line on stderr and exit code 2."""

import argparse
import pathlib
import sys

from tello_mj import gl

PRESET_NAMES = ("front", "bottom", "diagonal", "half", "fisheye")  # camera.PRESETS, without MuJoCo
SHIPPED_MODEL = pathlib.Path(__file__).parent / "models" / "tello-fisheye"
POLICIES = ("model", "oracle", "random")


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


def _positive_int(text: str) -> int:
  value = _non_negative_int(text)
  if value == 0:
    raise argparse.ArgumentTypeError("must be >= 1, got 0")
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

  col = commands.add_parser("collect", help="collect a labelled dataset (HDF5)",
                            description="Flies random scenes along their optimal paths and writes "
                            "images, sensors, previous commands and labels. Rerun the same command "
                            "to resume an interrupted collection.")
  col.add_argument("--samples", type=_positive_int, required=True, help="samples to collect")
  col.add_argument("--out", type=pathlib.Path, required=True, help="output .h5 file")
  col.add_argument("--method", choices=("sophisticated", "naive"), default="sophisticated",
                   help="sophisticated: whole optimal flights (default); naive: random poses")
  col.add_argument("--camera", choices=PRESET_NAMES, default="fisheye", help="camera preset")
  col.add_argument("--workers", type=_positive_int, default=1, help="processes (default 1)")
  col.add_argument("--seed", type=_non_negative_int, default=0, help="collection seed (default 0)")
  col.add_argument("--single-labels", action="store_true",
                   help="store only the search's command, not the set of all optimal ones "
                   "(collection ~3x faster)")
  col.set_defaults(run=_collect)

  tr = commands.add_parser("train", help="train the thesis CNN on a dataset (pure JAX)",
                           description="Trains with class-weighted cross-entropy and Adam, keeps the "
                           "epoch with the best validation macro-F1, and writes model.npz, "
                           "model.json, metrics.json, confusion.png and history.json into --out.")
  tr.add_argument("--data", type=pathlib.Path, required=True, help="dataset (.h5) from collect")
  tr.add_argument("--out", type=pathlib.Path, required=True, help="run directory, e.g. runs/NAME")
  tr.add_argument("--epochs", type=_positive_int, default=100, help="epoch budget (default 100)")
  tr.add_argument("--batch", type=_positive_int, default=32, help="batch size (default 32)")
  tr.add_argument("--patience", type=_positive_int, default=10,
                  help="epochs without a better validation macro-F1 before stopping (default 10)")
  tr.add_argument("--seed", type=_non_negative_int, default=0, help="initialisation and shuffling seed")
  tr.add_argument("--resume", action="store_true", help="continue from --out/checkpoint.npz")
  tr.add_argument("--bf16", action="store_true", help="compute in bfloat16 (for accelerators)")
  tr.add_argument("--target", choices=("label", "set"), default="label",
                  help="label: the search's command (default); set: any command of the optimal set "
                  "(the best epoch is then the one with the best validation set accuracy)")
  tr.add_argument("--cache-gb", type=float, default=4.0,
                  help="hold the training split in memory when it fits (default 4 GB)")
  tr.set_defaults(run=_train)

  def policy_options(p):
    p.add_argument("--model", type=pathlib.Path, default=SHIPPED_MODEL,
                   help="trained run directory (default: the shipped tello-fisheye model)")
    p.add_argument("--policy", choices=POLICIES, default="model",
                   help="model (default), oracle (the optimal-path search) or random")
    p.add_argument("--camera", choices=PRESET_NAMES, default=None,
                   help="camera preset (default: the model's; fisheye for oracle/random)")
    p.add_argument("--seed", type=_non_negative_int, default=0, help="test-scene seed (default 0)")

  ev = commands.add_parser("eval", help="closed-loop test flights and a report with pictures",
                           description="Flies --flights test flights (flight k in scene k of --seed) "
                           "and writes report.json, report.md, flights.csv, flights.json and PNGs.")
  ev.add_argument("--flights", type=_positive_int, default=1000, help="test flights (default 1000)")
  policy_options(ev)
  ev.add_argument("--workers", type=_positive_int, default=1, help="processes (default 1)")
  ev.add_argument("--out", type=pathlib.Path, default=pathlib.Path("reports/eval"),
                  help="report directory (default reports/eval)")
  ev.set_defaults(run=_eval)

  fl = commands.add_parser("fly", help="one test flight as a video (velocity implementation)",
                           description="Flies test flight --flight of --seed as `eval` would, with "
                           "the velocity implementation, and writes an mp4 of the drone camera "
                           "beside a top-down map, plus the command log (.log).")
  policy_options(fl)
  fl.add_argument("--flight", type=_non_negative_int, default=0,
                  help="which test flight of --seed (default 0)")
  fl.add_argument("--fps", type=_positive_int, default=30, help="video frames per second (default 30)")
  fl.add_argument("--out", type=pathlib.Path, default=pathlib.Path("flight.mp4"), help="video (.mp4)")
  real = fl.add_argument_group("a real Tello (docs/real-tello.md: read the safety notes first)")
  real.add_argument("--real", action="store_true",
                    help="fly a real Tello (or `tello-mj serve`) over the SDK instead of the simulator")
  real.add_argument("--tello-ip", default=None, help="drone address (default with --real: 192.168.10.1)")
  real.add_argument("--tello-port", type=_port, default=8889, help="drone command port (default 8889)")
  real.add_argument("--video-port", type=_port, default=11111, help="local video port (default 11111)")
  real.add_argument("--local-port", type=_non_negative_int, default=0,
                    help="local port for replies (default 0: any free one; 8889 as DJITelloPy uses)")
  real.add_argument("--max-commands", type=_positive_int, default=100, help="command limit (default 100)")
  real.add_argument("--battery-floor", type=_non_negative_int, default=20,
                    help="no takeoff below, land at this battery %% (default 20)")
  real.add_argument("--allow-camera-mismatch", action="store_true",
                    help="fly a model trained on another camera than the Tello's (front)")
  fl.set_defaults(run=_fly)

  dg = commands.add_parser("dagger", help="DAgger: fly the model, label with the oracle, retrain",
                           description="Round 0 collects oracle flights and trains; each later round "
                           "flies the current model (the oracle acting with probability beta^round), "
                           "labels every visited state with the oracle's optimal set, appends it and "
                           "retrains from the last weights. Rerun the same command to resume.")
  dg.add_argument("--rounds", type=_positive_int, required=True, help="rounds, round 0 included")
  dg.add_argument("--samples-per-round", type=_positive_int, required=True, help="new samples a round")
  dg.add_argument("--first-round-samples", type=_positive_int, default=None,
                  help="oracle samples of round 0 (default --samples-per-round)")
  dg.add_argument("--out", type=pathlib.Path, required=True, help="run directory, e.g. runs/NAME")
  dg.add_argument("--seed", type=_non_negative_int, default=0, help="rooms and training seed")
  dg.add_argument("--beta", type=float, default=0.5, help="oracle share base: beta^round (default 0.5)")
  dg.add_argument("--target", choices=("label", "set"), default="set", help="training target (set)")
  dg.add_argument("--epochs", type=_positive_int, default=10, help="epochs a round (default 10)")
  dg.add_argument("--patience", type=_positive_int, default=10, help="early-stopping patience")
  dg.add_argument("--eval-flights", type=_positive_int, default=200,
                  help="test flights after each round (default 200, seed 0 as eval)")
  dg.add_argument("--camera", choices=PRESET_NAMES, default="fisheye", help="camera preset")
  dg.add_argument("--workers", type=_positive_int, default=1, help="processes (default 1)")
  dg.set_defaults(run=_dagger)

  sv = commands.add_parser("serve", help="the simulator behind the Tello SDK's UDP protocol",
                           description="Answers Tello SDK 2.0 commands on UDP, sends state packets "
                           "at 10 Hz to the client's port 8890 and, after streamon, MJPEG video to "
                           "its port 11111. DJITelloPy on the same host: see docs/djitellopy.md.")
  sv.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
  sv.add_argument("--port", type=_port, default=8889,
                  help="command port (default 8889; use e.g. 9889 for a client on the same host)")
  sv.add_argument("--scene", default="0", help="scene seed (as gen-scene --seed) or a gen-scene "
                  "directory (default 0)")
  sv.add_argument("--velocity", action="store_true",
                  help="velocity implementation: moves take real time and reply ok when done")
  sv.add_argument("--camera", choices=PRESET_NAMES, default="front",
                  help="camera preset (default front, the real Tello's)")
  sv.add_argument("--record", type=pathlib.Path, default=None, help="mp4 of what the camera saw")
  sv.add_argument("--state-port", type=_port, default=8890, help="client port for state (8890)")
  sv.add_argument("--video-port", type=_port, default=11111, help="client port for video (11111)")
  sv.add_argument("--verbose", action="store_true", help="print every command and reply")
  sv.set_defaults(run=_serve)
  return parser


def _port(text: str) -> int:
  value = _non_negative_int(text)
  if not 1 <= value <= 65535:
    raise argparse.ArgumentTypeError(f"must be a port in 1..65535, got {value}")
  return value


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


def _collect(args: argparse.Namespace) -> None:
  from tello_mj import dataset
  _writable_dir(args.out.parent if str(args.out.parent) else pathlib.Path("."))
  # A bad existing file: one line, exit 2, untouched (inspect only reads).
  start = dataset.inspect(args.out)["n_samples"] if args.out.exists() else 0
  gl.choose_backend()
  import cv2
  import numpy as np
  from tello_mj import collect, plots, progress
  from tello_mj.config import CameraConfig
  from tello_mj.drone import ACTIONS
  config = collect.CollectConfig(samples=args.samples, method=args.method, seed=args.seed,
                                 camera=CameraConfig(preset=args.camera),
                                 optimal_sets=not args.single_labels)
  if start >= args.samples:
    print(f"{args.out} already holds {start:,} samples", file=sys.stderr)
  elif start:
    print(f"resuming {args.out} at {start:,} samples", file=sys.stderr)
  bar = progress.Progress(args.samples, "collect", start=start)
  summary = collect.run(config, args.out, workers=args.workers,
                        progress=lambda n, f: bar.update(n, f"flights {f:,}"))
  bar.close()
  seconds = bar.seconds
  with dataset.Dataset(args.out) as data:
    counts = np.bincount(data.labels(), minlength=len(ACTIONS))
  png = args.out.with_suffix(".labels.png")
  cv2.imwrite(str(png), plots.bar_chart(counts, ACTIONS, f"labels of {args.out.name}"))
  rate = (summary["samples"] - start) / max(seconds, 1e-9)
  print(f"collected {summary['samples']:,} samples in {summary['flights']:,} flights to {args.out}; "
        f"{seconds:.1f} s ({rate:,.0f} samples/s this run)")
  shares = ", ".join(f"{a} {c:,} ({100 * c / max(counts.sum(), 1):.1f}%)" for a, c in zip(ACTIONS, counts))
  print(f"labels: {shares}")
  print(f"label histogram: {png}")


def _train(args: argparse.Namespace) -> None:
  from tello_mj import dataset
  if not args.data.exists():
    raise CliError(f"--data {args.data}: no such file")
  dataset.inspect(args.data)  # a bad file: one line, exit 2
  _writable_dir(args.out)
  from train_jax import checkpoint, train
  config = train.TrainConfig(epochs=args.epochs, batch=args.batch, patience=args.patience,
                             seed=args.seed, bf16=args.bf16, cache_bytes=int(args.cache_gb * 2**30),
                             target=args.target)
  try:
    result = train.fit(config, args.data, args.out, resume=args.resume)
  except checkpoint.CheckpointError as e:
    raise CliError(str(e)) from None
  test = result["test"]
  score = train.SELECT_BY[args.target]
  print(f"trained {result['epochs']} epochs; best validation {score.replace('_', ' ').replace('macro f1', 'macro-F1')} "
        f"{100 * result['best_val_' + score]:.2f}%")
  print(f"test: accuracy {100 * test['accuracy']:.2f}%, macro-F1 {100 * test['macro_f1']:.2f}%, "
        f"set accuracy {100 * test['set_accuracy']:.2f}% (prediction among the optimal commands)")
  for name, row in test["per_class"].items():
    print(f"  {name:8s} precision {100 * row['precision']:5.1f}%  recall {100 * row['recall']:5.1f}%"
          f"  F1 {100 * row['f1']:5.1f}%  ({row['support']:,} samples)")
  print(f"model: {args.out / 'model.npz'} (+ model.json, metrics.json, confusion.png, history.json)")


def _policy(args: argparse.Namespace):
  """(picklable policy factory, CameraConfig, description), checked here before any flight."""
  import functools
  from tello_mj import evaluate
  from tello_mj.config import CameraConfig
  if args.policy == "oracle":
    return evaluate.OraclePolicy, CameraConfig(preset=args.camera or "fisheye"), "oracle"
  if args.policy == "random":
    return (functools.partial(evaluate.RandomPolicy, args.seed),
            CameraConfig(preset=args.camera or "fisheye"), "random")
  from train_jax import checkpoint
  if not (args.model / "model.json").exists():
    hint = (" (the shipped model is missing: reinstall tello-mj, or pass --model runs/NAME)"
            if args.model == SHIPPED_MODEL else "")
    raise CliError(f"--model {args.model}: no model.json there{hint}")
  try:
    policy = evaluate.ModelPolicy(args.model, camera=args.camera)
  except checkpoint.CheckpointError as e:  # its message names the directory
    raise CliError(str(e)) from None
  except (OSError, KeyError, TypeError, ValueError) as e:
    raise CliError(f"--model {args.model}: not a usable model ({e})") from None
  preset = policy.policy.card.get("camera", {}).get("preset", "fisheye")
  height, width = policy.policy.image_shape  # render what the model was trained on
  camera = CameraConfig(preset=preset, width=width, height=height)
  name = "shipped tello-fisheye" if args.model == SHIPPED_MODEL else str(args.model)
  return functools.partial(evaluate.ModelPolicy, args.model, preset), camera, name


def _eval(args: argparse.Namespace) -> None:
  import json
  out = _writable_dir(args.out)
  gl.choose_backend()  # before anything imports MuJoCo
  make_policy, camera, name = _policy(args)
  from tello_mj import evaluate, progress, report
  config = evaluate.EvalConfig(flights=args.flights, seed=args.seed, camera=camera)
  bar = progress.Progress(args.flights, "eval", unit="flights")

  def show(records):
    n = len(records)
    share = {o: sum(r["outcome"] == o for r in records) / n for o in evaluate.OUTCOMES}
    bar.update(n, f"landed on platform {100 * share['landed_on_platform']:.1f}%  crashed "
               f"{100 * share['crashed']:.1f}%")

  records = evaluate.run(config, make_policy, workers=args.workers, progress=show)
  bar.close()
  seconds = {k: sum(r["seconds"][k] for r in records) for k in records[0]["seconds"]}
  timing = {"wall_s": bar.seconds, "workers": args.workers, "stage_s": seconds}
  (out / "timing.json").write_text(json.dumps(timing, indent=2) + "\n")
  meta = {"policy": name, "seed": args.seed, "camera": camera.preset, "config": config.to_dict()}
  rep = report.write(records, meta, out, config.room)
  print(f"{args.flights:,} flights in {bar.seconds:.1f} s ({args.workers} worker"
        f"{'s' if args.workers > 1 else ''}); policy {name}, seed {args.seed}")
  for o in evaluate.OUTCOMES:
    print(f"  {o.replace('_', ' '):20s} {rep['counts'][o]:6,}  {100 * rep['outcomes'][o]:5.1f}%")
  total = sum(seconds.values()) or 1.0
  print("time per stage (summed over workers): " +
        ", ".join(f"{k} {v:.1f} s ({100 * v / total:.0f}%)" for k, v in seconds.items()))
  print(f"report: {out / 'report.md'} (+ report.json, flights.csv, flights.json, *.png)")


def _fly(args: argparse.Namespace) -> None:
  if args.real:
    return _fly_real(args)
  if args.tello_ip is not None:
    raise CliError("--tello-ip needs --real (without it, fly flies the simulator)")
  if args.out.suffix.lower() != ".mp4":
    raise CliError(f"--out {args.out}: the video must be an .mp4 file")
  _writable_dir(args.out.parent if str(args.out.parent) else pathlib.Path("."))
  gl.choose_backend()
  make_policy, camera, name = _policy(args)
  from tello_mj import evaluate, fly
  config = evaluate.EvalConfig(flights=args.flight + 1, seed=args.seed, camera=camera)
  record = fly.fly_video(config, make_policy, args.flight, args.out, fps=args.fps)
  log = args.out.with_suffix(".log")
  log.write_text("\n".join(record["log"]) + f"\noutcome: {record['outcome']}\n")
  print("\n".join(record["log"]))
  print(f"{record['outcome'].replace('_', ' ')} after {record['flight_length']} commands "
        f"(optimal {record['bfs_length']}), end {record['end_distance']:.2f} m from the platform centre")
  print(f"video: {args.out} ({record['frames']} frames at {args.fps} fps); log: {log}")


def _dagger(args: argparse.Namespace) -> None:
  if not 0.0 <= args.beta <= 1.0:
    raise CliError(f"--beta must be in [0, 1], got {args.beta}")
  _writable_dir(args.out)
  gl.choose_backend()
  from tello_mj import dagger
  from tello_mj.config import CameraConfig
  from tello_mj.dataset import DatasetError
  from train_jax.checkpoint import CheckpointError
  config = dagger.DaggerConfig(rounds=args.rounds, samples_per_round=args.samples_per_round,
                               first_round_samples=args.first_round_samples, seed=args.seed, beta=args.beta, target=args.target, epochs=args.epochs,
                               patience=args.patience, eval_flights=args.eval_flights,
                               camera=CameraConfig(preset=args.camera))
  from tello_mj.progress import Progress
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
    state = dagger.run(config, args.out, workers=args.workers, progress=show,
                       log=lambda line: print(line, flush=True))
  except (DatasetError, CheckpointError) as e:
    raise CliError(str(e)) from None
  finally:
    for bar in bars.values():
      bar.close()
  last = state["rounds"][-1]
  print(f"{len(state['rounds'])} rounds, {last['samples']:,} labelled samples; last round: landed "
        f"{100 * last['outcomes']['landed_on_platform']:.1f}%, crashed {100 * last['outcomes']['crashed']:.1f}%")
  print(f"curve: {args.out / 'dagger.json'}, {args.out / 'dagger.png'}; model: {args.out / ('round_' + str(last['round']))}")


def _fly_real(args: argparse.Namespace) -> None:
  from tello_mj import client, realfly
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


def _serve(args: argparse.Namespace) -> None:
  import signal
  import threading
  if args.record is not None:
    if args.record.suffix.lower() != ".mp4":
      raise CliError(f"--record {args.record}: the video must be an .mp4 file")
    _writable_dir(args.record.parent if str(args.record.parent) else pathlib.Path("."))
  gl.choose_backend()
  from tello_mj import server
  session, camera, described = server.make_session(args.scene, args.velocity, args.camera)
  config = server.ServerConfig(host=args.host, port=args.port, state_port=args.state_port,
                               video_port=args.video_port, record=args.record, verbose=args.verbose)
  stop = threading.Event()
  signal.signal(signal.SIGTERM, lambda *_: stop.set())  # a clean stop: the --record video is closed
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
