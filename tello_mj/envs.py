"""The rooms as a Gymnasium environment: `gymnasium.make("tello_mj/TelloLand-v1")` after
`import tello_mj.envs` (or `gymnasium.make("tello_mj.envs:tello_mj/TelloLand-v1")`).

An episode is one evaluation flight: `reset(seed=s)` loads test room s of the evaluator's stream
(`tello-mj eval --seed 0`, flight s), the drone landed at its start, so episodes and `eval` flights
compare room by room; `reset(options={"scene": "path/scene.json"})` loads a given room instead.

- Actions: `Discrete(5)`, the action table of `tello_mj.actions` (takeoff, land, forward 20 cm,
  cw 10 deg, ccw 10 deg). A command the SDK refuses is a no-op that still counts.
- Observations: a dict of what the evaluator gives a policy: `image` (120, 160, 1) uint8 grey,
  `sensors` (3,) float32 (height m, distance from takeoff m, commands since takeoff; finite bounds)
  and `prev_commands` (2,) int64 in 0..5, `MultiDiscrete([6, 6])` (the last command, the one
  before: 0 for none, a + 1 for command a; `decode_prev` gives the -1..4 that tello_mj's policies
  take). The spaces start at 0, as Stable-Baselines3, CleanRL-style loops and RLlib expect;
  TelloLand-v0 had -1..4 there (Gymnasium says to use v1).
- Reward: +1 for landing on the platform (within 0.30 m of its centre), -1 for a crash, 0 otherwise,
  minus `command_cost` for every command. `terminated` on any landing or a crash; `truncated`
  after `max_commands` commands (the environment counts them; it is registered without a
  TimeLimit).
- `info`: `outcome` (as `eval`'s, "flying" until the episode ends), `distance` (m, horizontal, to
  the platform centre), `commands`; with `oracle=True` also `optimal_set`, the 5-bit mask of the
  commands that start a shortest path from here (bit a for action a; 0 when none).
- `render_mode="rgb_array"`: the camera view beside a top-down map, RGB.
- The GL context is made at the first `reset`, not in the constructor (so that libraries imported
  after `gymnasium.make`, such as PyTorch's, start before it), and again in a process forked after
  it: a context does not survive a fork.

Gymnasium is an optional extra: `pip install 'tello-mj[gym]'`.
"""

try:
  import gymnasium
  from gymnasium import spaces
except ImportError as e:  # the core does not need it
  raise ImportError("tello_mj.envs needs Gymnasium: pip install 'tello-mj[gym]' "
                    "(or pip install 'gymnasium>=1.0')") from e

import math
import os

import cv2
import numpy as np

from tello_mj import actions
from tello_mj.oracle.labeller import optimal_set
from tello_mj.pipeline import flight, video
from tello_mj.sim import scene
from tello_mj.sim.camera import Camera, check_preset
from tello_mj.sim.config import CameraConfig, DroneConfig, RoomConfig
from tello_mj.sim.rig import Rig

ENV_ID = "tello_mj/TelloLand-v1"
PLATFORM_RADIUS = 0.30  # m: landed this close to the centre is on the platform (as `eval`)
RENDER_HEIGHT = 360  # px of the rgb_array frame
SEED_WORDS = 2**63  # seeds without `reset(seed=...)` are drawn below this


class TelloLandEnv(gymnasium.Env):
  """Fly a Tello from its landed start to the landing platform of a cluttered room (see module)."""

  metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

  def __init__(self, render_mode: str | None = None, camera: str = "fisheye", room: RoomConfig = RoomConfig(),
               drone: DroneConfig = DroneConfig(), max_commands: int = 100, command_cost: float = 0.0,
               oracle: bool = False, eval_seed: int = 0):
    if render_mode not in (None, *self.metadata["render_modes"]):
      raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
    if max_commands <= 0:
      raise ValueError(f"max_commands must be positive, got {max_commands}")
    self.render_mode, self.max_commands, self.command_cost = render_mode, max_commands, command_cost
    self.oracle, self.eval_seed = oracle, eval_seed
    check_preset(camera)
    self._make = (room, drone, CameraConfig(preset=camera))
    self._rig, self._pid = None, None
    h, w = self._make[2].height, self._make[2].width
    self.action_space = spaces.Discrete(actions.N_ACTIONS)
    self.observation_space = spaces.Dict({
        "image": spaces.Box(0, 255, (h, w, 1), np.uint8),
        "sensors": spaces.Box(np.array([-room.size[2], 0.0, 0.0], np.float32),  # the room bounds them
                              np.array([room.size[2], math.hypot(*room.size), max_commands], np.float32),
                              dtype=np.float32),
        "prev_commands": spaces.MultiDiscrete([actions.N_ACTIONS + 1] * actions.N_PREV, dtype=np.int64),
    })
    self.params = None
    self.room_index = None
    self._prev, self._trail, self._ended = None, [], None

  @property
  def rig(self) -> Rig:
    """The stage, drone and camera, made on first use; in a forked process, a camera of its own
    (the stage and the drone, plain memory, carry over with the episode in progress)."""
    if self._rig is None:
      self._rig = Rig(*self._make)
    elif self._pid != os.getpid():
      self._stale = self._rig.camera  # (the parent's GL context: kept, never freed from here)
      self._rig.camera = Camera(self._rig.stage.model, self._make[2])
      if self.params is not None:
        self._rig.camera.set_look(self.params.appearance)
    self._pid = os.getpid()
    return self._rig

  # ---------------------------------------------------------------------------------------------

  def reset(self, *, seed: int | None = None, options: dict | None = None):
    super().reset(seed=seed)
    options = options or {}
    drone = self.rig.drone
    if "scene" in options:
      self.params, self.room_index = scene.load_scene(options["scene"]), None
      self.rig.load(self.params)
    else:
      index = seed if seed is not None else int(self.np_random.integers(SEED_WORDS))
      rng = flight.evaluation_rng(self.eval_seed, index)
      self.params, _, _ = flight.solvable_scene(rng, self.rig, f"environment room {index}")
      self.room_index = index
    self._prev = actions.first_previous(drone.n_commands)
    self._trail, self._ended = [drone.position[:2].copy()], None
    return self._observation(), self._info()

  def step(self, action):
    if self.params is None:
      raise RuntimeError("call reset() before step()")
    if self._ended is not None:
      raise RuntimeError("the episode has ended; call reset()")
    action = int(action)
    if not self.action_space.contains(action):
      raise ValueError(f"action must be in 0..{actions.N_ACTIONS - 1}, got {action}")
    drone = self.rig.drone
    _, end = flight.command(drone, action)
    self._prev = actions.push(self._prev, action)
    self._trail.append(drone.position[:2].copy())
    commands = len(self._trail) - 1
    terminated = end is not None
    truncated = not terminated and commands >= self.max_commands
    reward = -self.command_cost
    if terminated or truncated:
      self._ended = flight.outcome(drone, self.params, PLATFORM_RADIUS)
      reward += {"landed_on_platform": 1.0, "crashed": -1.0}.get(self._ended, 0.0)
    return self._observation(), reward, terminated, truncated, self._info()

  def render(self):
    if self.render_mode != "rgb_array":
      return None
    drone = self.rig.drone
    frame = video.view_and_map(self.params, self.rig.camera.render(drone.data), drone, self._trail, RENDER_HEIGHT)
    return cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)

  def close(self):
    if self._rig is not None and self._pid == os.getpid():
      self._rig.close()
    self._rig = None

  # ---------------------------------------------------------------------------------------------

  def _observation(self) -> dict:
    drone = self.rig.drone
    image = self.rig.camera.render(drone.data)
    return {"image": image[..., None], "sensors": drone.sensors(),
            "prev_commands": np.array(self._prev, np.int64) + 1}

  def _info(self) -> dict:
    drone, p = self.rig.drone, self.params.platform
    info = {"outcome": self._ended or "flying", "commands": len(self._trail) - 1,
            "distance": math.hypot(drone.position[0] - p.x, drone.position[1] - p.y),
            "room": self.room_index}
    if self.oracle:
      info["optimal_set"] = optimal_set(drone, self.params) if self._ended is None else 0
    return info


def decode_prev(prev_commands) -> np.ndarray:
  """An observation's `prev_commands` (0: none, a + 1: command a) as tello_mj's policies take them
  (train_jax.policy.Policy, flight.Observation): -1 for none, a for command a."""
  return np.asarray(prev_commands, np.int64) - 1


def act_on_optimal_set(mask: int) -> int:
  """The first command of an optimal set (a policy that follows `info["optimal_set"]`)."""
  if not mask:
    raise ValueError("the optimal set is empty: no command reaches the platform from here")
  return (int(mask) & -int(mask)).bit_length() - 1


if ENV_ID not in gymnasium.registry:
  gymnasium.register(id=ENV_ID, entry_point="tello_mj.envs:TelloLandEnv")
