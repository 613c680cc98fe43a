"""Fly the shipped model and the oracle through the Gymnasium environment and print their outcomes.

    pip install 'tello-mj[gym]'     # (make demo / make test install it into .venv)
    python examples/fly_env.py --rooms 10

Room k is test flight k of `tello-mj eval`, so the outcomes match `eval --flights 10`'s.
"""

import argparse
import collections
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium  # noqa: E402

import tello_mj.envs as envs  # noqa: E402
from tello_mj.models import SHIPPED_MODEL  # noqa: E402
from train_jax.policy import Policy  # noqa: E402


def fly(env, policy, rooms: int) -> collections.Counter:
  outcomes = collections.Counter()
  for k in range(rooms):
    obs, info = env.reset(seed=k)
    done = False
    while not done:
      obs, reward, terminated, truncated, info = env.step(policy(obs, info))
      done = terminated or truncated
    outcomes[info["outcome"]] += 1
  return outcomes


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--rooms", type=int, default=10)
  args = parser.parse_args()
  model = Policy(SHIPPED_MODEL)  # (image, sensors, previous commands) -> command
  with gymnasium.make("tello_mj/TelloLand-v0", oracle=True) as env:
    shipped = fly(env, lambda obs, info: model(obs["image"][..., 0], obs["sensors"], obs["prev_commands"]),
                  args.rooms)
    oracle = fly(env, lambda obs, info: envs.act_on_optimal_set(info["optimal_set"]), args.rooms)
  print(f"shipped model, {args.rooms} rooms: {dict(shipped)}")
  print(f"oracle (its optimal sets), {args.rooms} rooms: {dict(oracle)}")


if __name__ == "__main__":
  main()
