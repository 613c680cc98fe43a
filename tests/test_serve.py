"""The Tello SDK on the simulator: protocol rules, a real DJITelloPy client, fuzzing."""

import math
import re
import socket
import threading
import time

import numpy as np
import pytest

from conftest import make_scene
from tello_mj import scene, sdk, server
from tello_mj.config import DroneConfig
from tello_mj.drone import Drone

STATE = re.compile(r"pitch:-?\d+;roll:-?\d+;yaw:-?\d+;vgx:-?\d+;vgy:-?\d+;vgz:-?\d+;templ:\d+;temph:\d+;"
                   r"tof:\d+;h:-?\d+;bat:\d+;baro:-?\d+\.\d\d;time:\d+;agx:-?\d+\.\d\d;agy:-?\d+\.\d\d;"
                   r"agz:-?\d+\.\d\d;\r\n")


class Clock:
  def __init__(self):
    self.t = 0.0

  def __call__(self):
    return self.t


def _session(obstacles=(), mode="simple", clock=time.monotonic):
  params, model, data = make_scene(obstacles)  # start (1.0, 1.65) facing +x, 3.3 m room
  drone = Drone(model, data, DroneConfig(mode=mode))
  drone.reset(scene.start_position(params), params.start.yaw)
  return sdk.Session(drone, clock=clock)


def test_sdk_rules_ranges_and_replies():
  s = _session()
  assert s.handle("takeoff").startswith("error")  # not in SDK mode yet
  assert s.handle(b"command") == "ok"
  assert s.handle("forward 50").startswith("error")  # landed
  start = s.drone.position.copy()
  assert s.handle("takeoff") == "ok"
  assert s.drone.position[2] == pytest.approx(start[2] + 1.0)
  assert s.handle("takeoff").startswith("error")  # already flying
  for bad in ("forward 19", "forward 501", "forward 5_0", "forward +50", "forward 2e1", "forward",
              "forward 50 50", "cw 0", "cw 361", "go 10 10 10 50", "go 50 0 0 9", "go 501 0 0 50",
              "speed 101", "speed 9", "rc 0 0 0", "rc 0 0 0 101", "rc a b c d", "flip l", "fly 20"):
    assert s.handle(bad).startswith("error"), bad
  np.testing.assert_allclose(s.drone.position, start + [0, 0, 1.0])  # nothing moved it
  assert s.handle("forward 50") == "ok"
  assert s.handle("cw 90") == "ok"
  assert s.handle("left 30") == "ok"  # left of a drone facing -y is +x
  assert s.handle("go 0 0 -20 50") == "ok"
  np.testing.assert_allclose(s.drone.position, start + [0.8, 0, 0.8], atol=1e-9)
  assert s.yaw_deg() == 90  # clockwise positive, as the Tello reports
  assert s.handle("height?") == "80" and s.handle("speed?") == "100"
  assert s.handle("speed 50") == "ok" and s.handle("speed?") == "50"
  assert s.handle("tof?") == f"{10 * s.tof_cm()}mm" and 780 <= 10 * s.tof_cm() <= 800
  assert s.handle("sdk?") == "20" and s.handle("battery?") == "100"
  assert s.handle("rc 0 0 0 0") is None  # rc gets no reply, like the real drone
  assert s.handle("land") == "ok"
  assert s.drone.position[2] == pytest.approx(start[2]) and s.handle("height?") == "0"
  assert STATE.fullmatch(s.state())


def test_a_crash_drops_the_drone_and_later_moves_fail():
  wall = (1.5, 1.65, 0.0, (0.1, 3.3, 2.5))
  s = _session([wall])
  s.handle("command")
  s.handle("takeoff")
  assert s.handle("forward 100") == "error the drone crashed"
  assert not s.drone.flying and s.drone.position[2] < 0.1  # fell to the floor
  assert s.handle("forward 20").startswith("error") and s.handle("takeoff").startswith("error")
  assert s.handle("command") == "ok"  # still answering


def test_emergency_stops_the_motors_and_rc_flies_with_the_clock():
  clock = Clock()
  s = _session(clock=clock)
  s.handle("command")
  s.handle("takeoff")
  x0 = s.drone.position[0]
  s.handle("rc 0 50 0 0")  # half stick forward: 0.5 m/s
  for _ in range(10):
    clock.t += 0.05
    s.tick()
  assert s.drone.position[0] == pytest.approx(x0 + 0.25)
  state = dict(kv.split(":") for kv in s.state().strip().strip(";").split(";"))
  assert int(state["vgx"]) == 5 and int(state["time"]) == 0  # dm/s forward, 0.5 s of flight
  assert s.handle("stop") == "ok" and not s.rc.any()
  assert s.handle("emergency") == "ok"
  assert not s.drone.flying and s.drone.position[2] < 0.1
  clock.t += 100 * sdk.BATTERY_S_PER_PERCENT  # battery drains only while flying
  assert s.handle("battery?") == "100"
  s.handle("takeoff")
  clock.t += 9 * sdk.BATTERY_S_PER_PERCENT
  assert s.handle("battery?") == "91"


@pytest.fixture
def running():
  """A server on loopback port 9889 with a simple-mode drone in an empty room."""
  session = _session()
  srv = server.Server(session, server.ServerConfig(port=9889), log=lambda line: None)
  stop = threading.Event()
  thread = threading.Thread(target=srv.serve, args=(stop,), daemon=True)
  thread.start()
  yield srv
  stop.set()
  thread.join(timeout=5)
  srv.close()


def test_djitellopy_flies_the_simulator(running):
  from djitellopy import Tello
  from tello_mj.client import use_simulator
  drone = running.session.drone
  start = drone.position.copy()
  tello = use_simulator(Tello("127.0.0.1"), port=9889)
  tello.connect()
  assert tello.get_current_state()["bat"] == 100
  tello.takeoff()
  np.testing.assert_allclose(drone.position, start + [0, 0, 1.0], atol=1e-9)
  tello.move_forward(50)
  np.testing.assert_allclose(drone.position, start + [0.5, 0, 1.0], atol=1e-9)
  tello.rotate_clockwise(90)
  assert math.degrees(drone.yaw) == pytest.approx(-90.0)
  time.sleep(0.3)  # a state packet after the turn
  assert tello.get_height() == 100 and tello.get_yaw() == 90
  assert tello.query_height() == 100 and tello.query_distance_tof() == pytest.approx(98.0)
  tello.land()
  np.testing.assert_allclose(drone.position, start + [0.5, 0, 0], atol=1e-9)
  time.sleep(0.3)
  assert tello.get_height() == 0
  assert running.state_packets >= 3


def _fuzz(rng: np.random.Generator, n: int):
  """Datagrams that must all be refused: bytes, long lines, bad numbers, ranges, unknown words."""
  words = ["forward", "back", "left", "right", "up", "down", "cw", "ccw", "go", "speed", "rc"]
  for i in range(n):
    kind = i % 6
    if kind == 0:
      yield bytes(rng.integers(128, 256, rng.integers(1, 64), dtype=np.uint8))  # not ASCII
    elif kind == 1:
      yield ("forward " + "9" * int(rng.integers(1100, 5000))).encode()  # too long
    elif kind == 2:
      yield f"{rng.choice(words)} {rng.choice(['1.5', '2e3', '--3', '0x20', '', 'nan', '½', '20cm'])}".encode()
    elif kind == 3:
      word = str(rng.choice(["forward", "cw", "speed"]))
      outside = {"forward": [-5, 0, 19, 501, 10**6], "cw": [-1, 0, 361, 10**6], "speed": [-5, 0, 9, 101]}
      yield f"{word} {rng.choice(outside[word])}".encode()
    elif kind == 4:
      letters = np.array(list("abcdefghijklmnopqrstuvwxyz?"))
      yield ("zz" + "".join(rng.choice(letters, rng.integers(1, 12))) + " 20").encode()  # unknown word
    else:
      yield f"rc {' '.join(str(v) for v in rng.integers(-300, 300, rng.integers(1, 6)))} x".encode()


def test_ten_thousand_fuzzed_datagrams_get_errors_and_the_server_lives(running):
  sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
  sock.settimeout(2.0)
  target = ("127.0.0.1", 9889)
  try:
    sock.sendto(b"command", target)
    assert sock.recv(1024) == b"ok"
    for datagram in _fuzz(np.random.default_rng(0), 10_000):
      sock.sendto(datagram, target)
      reply = sock.recv(1024)
      assert reply.startswith(b"error"), (datagram[:40], reply)
    sock.sendto(b"command", target)
    assert sock.recv(1024) == b"ok"
    sock.sendto(b"takeoff", target)
    assert sock.recv(1024) == b"ok"
  finally:
    sock.close()
  assert running.datagrams == 10_003


def test_velocity_mode_replies_when_the_move_has_ended():
  session = _session(mode="velocity")
  srv = server.Server(session, server.ServerConfig(port=9889), log=lambda line: None)
  stop = threading.Event()
  thread = threading.Thread(target=srv.serve, args=(stop,), daemon=True)
  thread.start()
  sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
  sock.settimeout(10.0)
  try:
    for command in (b"command", b"takeoff"):
      sock.sendto(command, ("127.0.0.1", 9889))
      assert sock.recv(1024) == b"ok"
    t0 = time.monotonic()
    sock.sendto(b"forward 100", ("127.0.0.1", 9889))
    assert sock.recv(1024) == b"ok"
    seconds = time.monotonic() - t0
    assert 1.2 < seconds < 3.0  # 1 m at <= 1 m/s with 2 m/s^2 ramps takes 1.5 s
  finally:
    sock.close()
    stop.set()
    thread.join(timeout=5)
    srv.close()


def test_the_command_port_clash_is_explained():
  blocker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
  blocker.bind(("127.0.0.1", 9890))
  try:
    with pytest.raises(OSError, match="--port 9889"):
      server.Server(_session(), server.ServerConfig(port=9890))
  finally:
    blocker.close()
