"""The Tello SDK on the simulator: protocol rules, a real DJITelloPy client, fuzzing."""

import math
import re
import socket
import threading
import time

import numpy as np
import pytest
from conftest import free_port, make_scene, served

from tello_mj.sdk import protocol, server
from tello_mj.sim import scene
from tello_mj.sim.config import DroneConfig
from tello_mj.sim.drone import Drone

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
  return protocol.Session(drone, clock=clock)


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
  assert s.handle("tof?") == "800mm"  # the underside 0.8 m above the floor, as a Tello reads it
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
  clock.t += 100 * protocol.BATTERY_S_PER_PERCENT  # battery drains only while flying
  assert s.handle("battery?") == "100"
  s.handle("takeoff")
  clock.t += 9 * protocol.BATTERY_S_PER_PERCENT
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

  from tello_mj.sdk.client import use_simulator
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
  assert tello.query_height() == 100 and tello.query_distance_tof() == pytest.approx(100.0)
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


def _takeoff_then_turn_model(directory, preset="front"):
  """A hand-set network: takeoff while the command count is 0, then cw forever."""
  import jax

  from train_jax import checkpoint, model
  arch = model.Architecture()
  params = jax.tree_util.tree_map(np.zeros_like, model.init(jax.random.PRNGKey(0), arch))
  (w1, b1), (w2, b2), (w3, b3) = [(np.array(w), np.array(b)) for w, b in params["dense"]]
  w1[480 + 2, 0] = 1.0  # unit 0 = relu(commands since takeoff)
  w2[0, 0] = 1.0
  w3[0, 0] = -10.0  # takeoff logit 1 - 10 * commands
  b3[0], b3[3] = 1.0, 0.5  # cw logit 0.5: below takeoff at 0 commands, above the rest
  params["dense"] = [(w1, b1), (w2, b2), (w3, b3)]
  directory.mkdir()
  checkpoint.save_model(directory, params, {"architecture": arch.to_dict(), "camera": {"preset": preset}})
  return directory


def test_fly_real_against_serve_lands_on_the_kill_switch(tmp_path):
  import subprocess
  import sys
  tiny = _takeoff_then_turn_model(tmp_path / "tiny")
  session = _session()
  drone = session.drone
  video_port = free_port()
  with served(session, video_port) as (_, port):
    proc = subprocess.Popen(
        [sys.executable, "-m", "tello_mj.cli", "fly", "--real", "--tello-ip", "127.0.0.1",
         "--tello-port", str(port), "--video-port", str(video_port), "--model", str(tiny)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    for line in proc.stdout:
      lines.append(line.rstrip())
      if line.strip().startswith("3 cw"):
        proc.stdin.write("\n")  # the kill switch
        proc.stdin.flush()
        break
    rest, _ = proc.communicate(timeout=60)
    lines += rest.splitlines()
  assert proc.returncode == 0, "\n".join(lines)
  commands = [line.split()[1] for line in lines if re.match(r"\s*\d+ \w+ +-> ", line)]
  assert commands[:3] == ["takeoff", "cw", "cw"] and len(commands) <= 4  # at most one more in flight
  assert any("landing (the kill switch): land -> ok" in line for line in lines), lines
  assert not drone.flying and not drone.crashed
  assert drone.position[2] == pytest.approx(scene.TELLO_HALF[2])  # back on the floor
  assert math.degrees(drone.yaw) == pytest.approx(-10 * (len(commands) - 1))


def test_fly_real_refuses_a_fisheye_model(tmp_path, capsys):
  from tello_mj import cli
  fisheye = _takeoff_then_turn_model(tmp_path / "fish", preset="fisheye")
  assert cli.main(["fly", "--real", "--tello-ip", "127.0.0.1", "--model", str(fisheye)]) == 2
  err = capsys.readouterr().err
  assert "--allow-camera-mismatch" in err and len(err.strip().splitlines()) == 1
  assert cli.main(["fly", "--tello-ip", "127.0.0.1", "--model", str(fisheye)]) == 2
  assert "--tello-ip needs --real" in capsys.readouterr().err


def test_serve_cli_records_what_the_camera_saw_and_stops_cleanly(tmp_path):
  import signal
  import subprocess
  import sys

  import cv2
  video = tmp_path / "seen.mp4"
  proc = subprocess.Popen([sys.executable, "-m", "tello_mj.cli", "serve", "--port", "9891", "--scene", "3",
                           "--record", str(video)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True)
  try:
    assert "simulated Tello on udp 127.0.0.1:9891 (scene seed 3" in proc.stdout.readline()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(10)
    for command in (b"command", b"takeoff", b"cw 90", b"height?"):
      sock.sendto(command, ("127.0.0.1", 9891))
      assert sock.recv(1024) == (b"100" if command == b"height?" else b"ok")
    time.sleep(1.0)
    sock.close()
  finally:
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=30)
  assert proc.returncode == 0, out
  assert "stopped after 4 datagrams" in out
  capture = cv2.VideoCapture(str(video))
  frames = []
  while True:
    ok, frame = capture.read()
    if not ok:
      break
    frames.append(frame.mean())
  assert len(frames) >= 10 and frames[0] != frames[-1]  # 15 frames/s, and the view turned


def test_the_client_listens_on_the_drones_interface_only_and_takes_replies_from_the_drone_only():
  from tello_mj.sdk.client import TelloClient, TelloError, local_address
  assert local_address(("127.0.0.1", 8889)) == "127.0.0.1"
  with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as drone, \
       socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as stranger:
    drone.bind(("127.0.0.1", 0))
    stranger.bind(("127.0.0.1", 0))
    with TelloClient(("localhost", drone.getsockname()[1]), timeout=2.0) as client:
      assert client.sock.getsockname()[0] == "127.0.0.1"  # not every interface

      def answer():
        _, sender = drone.recvfrom(64)
        stranger.sendto(b"ok", sender)  # someone else's datagram comes first
        time.sleep(0.05)
        drone.sendto(b"error", sender)

      helper = threading.Thread(target=answer)
      helper.start()
      assert client.send("takeoff") == "error"  # the drone's reply, not the stranger's "ok"
      helper.join()
      with pytest.raises(TelloError, match="no reply"):
        client.send("battery?", timeout=0.2)  # nothing from the drone: a stranger cannot answer for it


def test_the_servers_outgoing_socket_is_bound_where_its_command_socket_is():
  from tello_mj.sdk import server
  session, camera, _ = server.make_session("3", False, "front")
  with camera, server.Server(session, server.ServerConfig(port=0), camera, log=lambda line: None) as srv:
    assert srv.out.getsockname()[0] == srv.sock.getsockname()[0] == "127.0.0.1"
