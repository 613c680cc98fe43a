"""Fly the shipped model and the oracle through the Gymnasium environment and print their outcomes.

    pip install 'tello-mj[gym]'     # (make demo / make test install it into .venv)
    python examples/fly_env.py --rooms 10

Room k is test flight k of `tello-mj eval`, so the outcomes match `eval --flights 10`'s, flight by
flight: the shipped model is recurrent, so its memory is reset at the start of every room, as
`eval` resets it.
"""

import argparse
import collections

import gymnasium

import tello_mj.envs as envs
from tello_mj.models import SHIPPED_MODEL
from train_jax.policy import Policy


def fly(env, policy, rooms: int, start=None) -> list[tuple[str, list[int]]]:
  """(outcome, commands sent) of rooms 0..rooms-1; `start()` is called as each room begins (a
  model with a memory forgets the last room there)."""
  flights = []
  for k in range(rooms):
    obs, info = env.reset(seed=k)
    if start is not None:
      start()
    sent, done = [], False
    while not done:
      sent.append(int(policy(obs, info)))
      obs, reward, terminated, truncated, info = env.step(sent[-1])
      done = terminated or truncated
    flights.append((info["outcome"], sent))
  return flights


def counts(flights) -> dict:
  return dict(collections.Counter(outcome for outcome, _ in flights))


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--rooms", type=int, default=10)
  args = parser.parse_args()
  model = Policy(SHIPPED_MODEL)  # (image, sensors, previous commands) -> command
  with gymnasium.make("tello_mj/TelloLand-v1", oracle=True) as env:
    shipped = fly(env, lambda obs, info: model(obs["image"][..., 0], obs["sensors"],
                                               envs.decode_prev(obs["prev_commands"])), args.rooms, start=model.reset)
    oracle = fly(env, lambda obs, info: envs.act_on_optimal_set(info["optimal_set"]), args.rooms)
  print(f"shipped model, {args.rooms} rooms: {counts(shipped)}")
  print(f"oracle (its optimal sets), {args.rooms} rooms: {counts(oracle)}")


if __name__ == "__main__":
  main()
