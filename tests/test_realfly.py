"""`fly --real`'s safety paths against a simulated Tello served in the test: the battery floor, the
command limit, a reply that never comes, video that stops, and a second press of the kill switch."""

import select
import socket
import threading

import numpy as np
import pytest
from conftest import free_port, make_scene, served

from tello_mj import actions
from tello_mj.sdk import protocol, realfly
from tello_mj.sim import scene
from tello_mj.sim.drone import Drone


class Clock:
  """Session time that moves only when a test moves it (battery drain is per motor second)."""

  def __init__(self):
    self.t = 0.0

  def __call__(self):
    return self.t


class Relay:
  """Passes datagrams between the flight and the server, but swallows the server's reply to the
  `drop`-th command that starts with `prefix` (a reply lost on the radio link)."""

  def __init__(self, target, prefix: str, drop: int):
    self.target, self.prefix, self.drop = target, prefix.encode(), drop
    self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    self.front.bind(("127.0.0.1", 0))
    self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    self.back.bind(("127.0.0.1", 0))
    self.address = self.front.getsockname()
    self.seen, self.swallow, self.client = 0, False, None
    self._stop = threading.Event()
    self._thread = threading.Thread(target=self._run, daemon=True)
    self._thread.start()

  def _run(self):
    while not self._stop.is_set():
      ready, _, _ = select.select([self.front, self.back], [], [], 0.05)
      for sock in ready:
        data, sender = sock.recvfrom(65535)
        if sock is self.front:
          self.client = sender
          if data.startswith(self.prefix):
            self.seen += 1
            self.swallow = self.seen == self.drop
          self.back.sendto(data, self.target)
        elif self.swallow:
          self.swallow = False
        else:
          self.front.sendto(data, self.client)

  def close(self):
    self._stop.set()
    self._thread.join(timeout=5)
    self.front.close()
    self.back.close()


def _session(clock):
  params, model, data = make_scene()
  drone = Drone(model, data)
  drone.reset(scene.start_position(params), params.start.yaw)
  return protocol.Session(drone, clock=clock)


def _fly(address, video_port, policy, log, **config):
  kill = realfly.KillSwitch(address, stdin=iter(()), log=log.append)
  try:
    config = realfly.RealFlightConfig(address=address, video_port=video_port, **config)
    return realfly.fly(policy, (120, 160), config, kill, log=log.append), kill
  finally:
    kill.close()


def _takeoff_then(action):
  def policy(image, sensors, prev):
    assert image.shape == (120, 160) and image.dtype == np.uint8
    return actions.TAKEOFF if prev[0] == actions.NO_COMMAND else action
  return policy


def _on_the_floor(drone):
  return not drone.flying and drone.position[2] == pytest.approx(scene.TELLO_HALF[2])


def test_no_takeoff_below_the_battery_floor():
  port = free_port()
  session = _session(Clock())
  with served(session, port) as address:
    log = []
    result, _ = _fly(address, port, _takeoff_then(actions.CW), log, battery_floor=101)
  assert result == {"commands": 0, "landed": True,
                    "reason": "an error: battery 100% is below the floor of 101%; charge it"}
  assert not session.drone.flying and session.drone.n_commands == 0


def test_reaching_the_battery_floor_lands():
  clock, port = Clock(), free_port()
  session = _session(clock)

  def draining(image, sensors, prev):  # each command costs 18 motor seconds: 2% of battery
    clock.t += 2 * protocol.BATTERY_S_PER_PERCENT
    return _takeoff_then(actions.CW)(image, sensors, prev)

  with served(session, port) as address:
    log = []
    result, _ = _fly(address, port, draining, log, battery_floor=85)
  assert result["reason"] == "the battery floor (82%)" and result["landed"], result
  assert result["commands"] == 11  # the battery is read every 10 commands: 10, then the landing
  assert any(line.startswith("landing (the battery floor (82%)): land -> ok") for line in log), log
  assert _on_the_floor(session.drone)


def test_the_command_limit_lands():
  port = free_port()
  session = _session(Clock())
  with served(session, port) as address:
    log = []
    result, _ = _fly(address, port, _takeoff_then(actions.CCW), log, max_commands=4)
  assert result == {"commands": 5, "landed": True, "reason": "the command limit"}
  assert [line.split()[1] for line in log if "->" in line][:4] == ["takeoff", "ccw", "ccw", "ccw"]
  assert session.drone.yaw == pytest.approx(np.radians(3 * actions.TURN_DEG))
  assert _on_the_floor(session.drone)


def test_a_lost_reply_lands_the_drone():
  port = free_port()
  session = _session(Clock())
  with served(session, port) as address:
    relay = Relay(address, prefix="cw", drop=2)  # the second `cw 10` is never answered
    try:
      log = []
      result, _ = _fly(relay.address, port, _takeoff_then(actions.CW), log, reply_timeout=1.0)
    finally:
      relay.close()
  assert result["reason"].startswith("an error") and result["landed"]
  assert any(line.startswith("landing (an error") and line.endswith("land -> ok") for line in log), log
  assert session.drone.n_commands == 4  # takeoff, cw, the unanswered cw (the drone did it), land
  assert _on_the_floor(session.drone)


def test_video_that_stops_lands_the_drone():
  port = free_port()
  session = _session(Clock())
  with served(session, port) as address:
    def policy(image, sensors, prev):
      if prev[0] == actions.CW:
        session.streaming = False  # the camera stops sending after the first turn
      return _takeoff_then(actions.CW)(image, sensors, prev)

    log = []
    result, _ = _fly(address, port, policy, log, frame_timeout=1.0)
  assert result["landed"] and "no video frame within" in result["reason"]
  assert result["commands"] == 4  # takeoff, cw, cw, land
  assert _on_the_floor(session.drone)


def test_a_second_press_of_the_kill_switch_sends_emergency():
  port = free_port()
  session = _session(Clock())
  presses = []
  with served(session, port) as address:
    def policy(image, sensors, prev):
      if prev[0] == actions.CW and not presses:
        presses.append(1)
        kill.press("Enter")
        kill.press("Enter")  # at once: motors off, no landing
      return _takeoff_then(actions.CW)(image, sensors, prev)

    log = []
    kill = realfly.KillSwitch(address, stdin=iter(()), log=log.append)
    try:
      config = realfly.RealFlightConfig(address=address, video_port=port)
      result = realfly.fly(policy, (120, 160), config, kill, log=log.append)
    finally:
      kill.close()
  assert result["reason"] == "the kill switch" and not result["landed"]
  assert any("EMERGENCY" in line for line in log) and not any(line.startswith("landing (") for line in log)
  assert not session.drone.flying and session.drone.position[2] < 0.1  # it fell to the floor


def test_a_policy_with_memory_is_reset_and_carries_its_state_through_a_flight():
  class Counting:  # its commands depend only on its own count of calls: takeoff, cw, cw, land
    def __init__(self):
      self.calls = 0

    def reset(self):
      self.calls = 0

    def __call__(self, image, sensors, prev):
      self.calls += 1
      return [actions.TAKEOFF, actions.CW, actions.CW, actions.LAND][min(self.calls - 1, 3)]

  policy, results = Counting(), []
  for _ in range(2):  # the same policy object flies twice: reset at each flight's start
    port = free_port()
    session = _session(Clock())
    with served(session, port) as address:
      log = []
      results.append(_fly(address, port, policy, log)[0])
    assert session.drone.yaw == pytest.approx(np.radians(-2 * actions.TURN_DEG)) and _on_the_floor(session.drone)
  assert results[0] == results[1] == {"commands": 4, "landed": True, "reason": "the policy landed"}


def test_a_video_reader_whose_stream_stopped_closes_at_once():
  import time

  from tello_mj.sdk import client
  reader = client.VideoReader(free_port(), bind="127.0.0.1")  # nothing ever streams there
  time.sleep(0.2)
  start = time.monotonic()
  reader.close()
  assert time.monotonic() - start < client.CLOSE_WAIT_S + 0.5
