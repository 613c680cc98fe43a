"""The learning action set: the five Tello SDK commands a policy chooses from, in label order.

Pure Python and numpy (no MuJoCo): the planner, the labeller, the flight loop, the dataset, the
network and `fly --real` all read the action table from here.
"""

import math

import numpy as np

NAMES = ("takeoff", "land", "forward", "cw", "ccw")  # label i is NAMES[i]
N_ACTIONS = len(NAMES)
TAKEOFF, LAND, FORWARD, CW, CCW = range(N_ACTIONS)
FORWARD_CM = 20  # `forward 20`
TURN_DEG = 10  # `cw 10`, `ccw 10`
FORWARD_M = FORWARD_CM / 100
TURN_RAD = math.radians(TURN_DEG)
ARGS = {"forward": FORWARD_CM, "cw": TURN_DEG, "ccw": TURN_DEG}  # the SDK argument of each move
NO_COMMAND = -1  # a previous command before the first one
N_PREV = 2  # previous commands a sample carries: the last, then the one before


def sdk_command(action: int) -> str:
  """The SDK text of an action, e.g. 'forward 20', 'cw 10', 'land'."""
  name = NAMES[action]
  return f"{name} {ARGS[name]}" if name in ARGS else name


def first_previous(n_commands: int) -> tuple[int, int]:
  """The previous commands of a flight's first sample: none, or a takeoff for a drone that was
  placed flying (it counts one command)."""
  return (NO_COMMAND, NO_COMMAND) if n_commands == 0 else (TAKEOFF, NO_COMMAND)


def push(prev: tuple[int, int], action: int) -> tuple[int, int]:
  """The previous commands after `action` was sent."""
  return (action, prev[0])


def one_hot(prev_commands) -> np.ndarray:
  """(..., N_PREV * N_ACTIONS) float32 one-hot of (..., N_PREV) previous commands; -1 is all zeros."""
  prev = np.asarray(prev_commands, np.int64)
  out = (prev[..., None] == np.arange(N_ACTIONS)).astype(np.float32)
  return out.reshape(*prev.shape[:-1], prev.shape[-1] * N_ACTIONS)
