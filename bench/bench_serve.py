"""SDK server benchmark: command round trips per second on loopback (simple mode) and the state
packet rate over 10 s.

    python -m bench.bench_serve --repeats 5

Writes its section into docs/benchmarks.md between `serve` markers.
"""

import argparse
import datetime
import os
import platform
import socket
import statistics
import sys
import threading
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from research import docs  # noqa: E402
from tello_mj.sdk import protocol, server
from tello_mj.sim import scene  # noqa: E402
from tello_mj.sim.config import RoomConfig  # noqa: E402
from tello_mj.sim.drone import Drone  # noqa: E402

BEGIN, END = docs.markers("serve")
PORT, STATE_PORT = 9889, 9890  # a state port of our own: nothing else on this host may hold it


def _server():
  params = scene.sample_scene(RoomConfig(), np.random.default_rng(0), 0)
  model = scene.build_spec(params).compile()
  drone = Drone(model, mujoco.MjData(model))
  drone.reset(scene.start_position(params), params.start.yaw)
  srv = server.Server(protocol.Session(drone), server.ServerConfig(port=PORT, state_port=STATE_PORT),
                      log=lambda line: None)
  stop = threading.Event()
  thread = threading.Thread(target=srv.serve, args=(stop,), daemon=True)
  thread.start()
  return srv, stop, thread


def round_trips(n: int) -> float:
  """Commands/s, one at a time, each waiting for its reply: takeoff, then cw/ccw 10 and reads."""
  sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
  sock.settimeout(5)
  target = ("127.0.0.1", PORT)
  for command in (b"command", b"takeoff"):
    sock.sendto(command, target)
    sock.recv(1024)
  cycle = [b"cw 10", b"ccw 10", b"height?", b"battery?"]
  t0 = time.perf_counter()
  for i in range(n):
    sock.sendto(cycle[i % 4], target)
    assert sock.recv(1024) != b""
  rate = n / (time.perf_counter() - t0)
  sock.sendto(b"land", target)
  sock.recv(1024)
  sock.close()
  return rate


def state_rate(seconds: float) -> tuple[float, float]:
  """(packets/s received over `seconds`, largest gap in ms) on the state port."""
  recv = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
  recv.bind(("127.0.0.1", STATE_PORT))
  recv.settimeout(1.0)
  cmd = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
  cmd.sendto(b"command", ("127.0.0.1", PORT))
  recv.recv(1024)  # the first packet starts the clock
  times = [time.perf_counter()]
  while times[-1] - times[0] < seconds:
    recv.recv(1024)
    times.append(time.perf_counter())
  recv.close()
  cmd.close()
  return (len(times) - 1) / (times[-1] - times[0]), 1000 * max(np.diff(times))


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--commands", type=int, default=5000)
  parser.add_argument("--repeats", type=int, default=5)
  parser.add_argument("--seconds", type=float, default=10.0)
  args = parser.parse_args()
  srv, stop, thread = _server()
  try:
    rates = [round_trips(args.commands) for _ in range(args.repeats)]
    hz, gap = state_rate(args.seconds)
  finally:
    stop.set()
    thread.join()
    srv.close()
  print(f"round trips/s: {[round(r) for r in rates]}; state {hz:.2f} Hz, largest gap {gap:.0f} ms",
        file=sys.stderr)
  lines = [BEGIN, "## SDK server (`tello-mj serve`)", "",
           f"{datetime.date.today()}, `python -m bench.bench_serve --commands {args.commands} --repeats "
           f"{args.repeats}` on {platform.machine()}, {os.cpu_count()} cores, loopback, simple "
           "implementation; one client sends a command, waits for its reply, sends the next.", "",
           "| measure | value |", "|---|---:|",
           f"| command round trips/s (median of {args.repeats} x {args.commands:,}) | "
           f"{statistics.median(rates):,.0f} |",
           f"| slowest of the {args.repeats} runs | {min(rates):,.0f} |",
           f"| state packets/s over {args.seconds:.0f} s (target 10 +- 1) | {hz:.2f} |",
           f"| largest gap between state packets | {gap:.0f} ms |", END]
  docs.write_section("serve", "\n".join(lines))


if __name__ == "__main__":
  main()
