"""Train Stable-Baselines3's PPO on the rooms, as an RL library takes any Gymnasium environment.

    pip install stable-baselines3       # (`make test-rl` makes an environment with it: .venv-rl)
    python examples/train_ppo.py --steps 1024

First `check_env` (Stable-Baselines3's own checks of the spaces and the API), then PPO with the
multi-input policy (a CNN on the image, the sensors and the previous commands beside it) for
`--steps` environment steps, then one greedy episode in test room 0. `--strict` fails on any warning
of the checks (what `make test-rl` runs). A few thousand steps teach it nothing yet: the point is
that it trains, unmodified.
"""

import argparse
import warnings

import gymnasium
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env

import tello_mj.envs as envs


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--steps", type=int, default=1024)
  parser.add_argument("--strict", action="store_true", help="fail on any warning of check_env")
  args = parser.parse_args()
  with gymnasium.make(envs.ENV_ID) as env:
    with warnings.catch_warnings(record=True) as caught:
      warnings.simplefilter("always")
      check_env(env.unwrapped)
    for w in caught:
      print(f"check_env warning: {w.message}")
    if args.strict and caught:
      raise SystemExit(f"check_env gave {len(caught)} warning(s)")
    print(f"check_env: {len(caught)} warnings")
    model = PPO("MultiInputPolicy", env, n_steps=256, batch_size=64, n_epochs=2, seed=0, verbose=0)
    model.learn(total_timesteps=args.steps)
    obs, info = env.reset(seed=0)
    for _ in range(envs.TelloLandEnv().max_commands):
      action, _ = model.predict(obs, deterministic=True)
      obs, reward, terminated, truncated, info = env.step(int(action))
      if terminated or truncated:
        break
  print(f"PPO trained {model.num_timesteps} steps; room 0: {info['outcome']} after {info['commands']} commands")


if __name__ == "__main__":
  main()
