"""The Gymnasium environment: Gymnasium's own checker, seeds as eval's rooms, rewards and ends."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import tello_mj.envs as envs
from tello_mj import actions
from tello_mj.pipeline import evaluate, flight
from tello_mj.sim import scene
from tello_mj.sim.config import RoomConfig


@pytest.fixture(scope="module")
def env():
  env = gymnasium.make(envs.ENV_ID, oracle=True)
  yield env
  env.close()


def test_gymnasiums_checker_passes_and_the_id_needs_no_import(env):
  check_env(env.unwrapped, skip_render_check=True)
  with gymnasium.make("tello_mj.envs:" + envs.ENV_ID, render_mode="rgb_array") as other:
    other.reset(seed=1)
    frame = other.render()
  assert frame.dtype == np.uint8 and frame.shape[0] == 360 and frame.shape[2] == 3 and frame.std() > 10


def test_the_spaces_are_of_the_kinds_and_ranges_rl_libraries_take_and_the_gl_context_waits_for_reset():
  with gymnasium.make(envs.ENV_ID) as made:
    env = made.unwrapped
    assert env._rig is None  # (no GL context yet: libraries imported after make start first)
    assert isinstance(env.action_space, gymnasium.spaces.Discrete) and env.action_space.start == 0
    for name, space in env.observation_space.spaces.items():
      if isinstance(space, gymnasium.spaces.Box):
        assert np.isfinite(space.low).all() and np.isfinite(space.high).all(), name
      else:
        assert isinstance(space, gymnasium.spaces.MultiDiscrete) and (space.start == 0).all(), name
    obs, _ = made.reset(seed=0)
    assert env._rig is not None and made.observation_space.contains(obs)
    for a in (actions.TAKEOFF, actions.CW):
      obs, *_ = made.step(a)
      assert made.observation_space.contains(obs)
  with pytest.warns(DeprecationWarning, match="v1"), pytest.raises(gymnasium.error.DeprecatedEnv, match="v1"):
    gymnasium.make("tello_mj/TelloLand-v0")  # the old spaces' version: Gymnasium names the new one


def test_the_same_seed_gives_the_same_first_observation(env):
  a, info = env.reset(seed=4)
  b, _ = env.reset(seed=4)
  c, _ = env.reset(seed=5)
  for key in a:
    np.testing.assert_array_equal(a[key], b[key])
  assert not np.array_equal(a["image"], c["image"])
  assert a["prev_commands"].tolist() == [0, 0] and a["sensors"].tolist() == [0, 0, 0]  # (0: none)
  assert info["outcome"] == "flying" and info["commands"] == 0 and info["room"] == 4


def _episode(env, seed, policy):
  obs, info = env.reset(seed=seed)
  total, steps = 0.0, 0
  while True:
    obs, reward, terminated, truncated, info = env.step(policy(obs, info))
    total, steps = total + reward, steps + 1
    if terminated or truncated:
      return total, steps, terminated, truncated, info


def test_the_oracle_flies_the_environment_as_it_flies_eval(env):
  records = evaluate.run(evaluate.EvalConfig(flights=5), flight.OraclePolicy())
  oracle = flight.OraclePolicy()
  for k, record in enumerate(records):
    oracle.reset()
    base = env.unwrapped

    def policy(obs, info, k=k):
      step = info["commands"]
      return oracle(flight.Observation(obs["image"][..., 0], obs["sensors"], envs.decode_prev(obs["prev_commands"]),
                                       k, step, base.rig.drone, base.params))

    taken = []
    reward, steps, terminated, truncated, info = _episode(env, k, lambda o, i: taken.append(policy(o, i)) or taken[-1])
    assert taken == record["actions"] and info["outcome"] == record["outcome"] == "landed_on_platform"
    assert (reward, terminated, truncated) == (1.0, True, False)
    assert info["distance"] == pytest.approx(record["end_distance"], abs=1e-4)


def test_following_the_optimal_set_lands_on_the_platform(env):
  for k in range(5):
    reward, steps, terminated, truncated, info = _episode(
        env, k, lambda obs, info: envs.act_on_optimal_set(info["optimal_set"]))
    assert (reward, terminated, info["outcome"]) == (1.0, True, "landed_on_platform")


def test_flying_into_a_wall_is_a_crash_and_turning_forever_is_truncated(env, tmp_path):
  wall = scene.SceneParams(room=RoomConfig(), platform=scene.Pose2D(0.6, 0.6, 0.0),
                           start=scene.Pose2D(2.9, 1.65, 0.0), obstacles=())  # 0.4 m before the +x wall
  scene.save_scene(wall, tmp_path / "wall.json")
  env.reset(options={"scene": str(tmp_path / "wall.json")})
  obs, reward, terminated, truncated, info = env.step(actions.TAKEOFF)
  assert envs.decode_prev(obs["prev_commands"]).tolist() == [actions.TAKEOFF, -1]
  assert obs["sensors"][0] == pytest.approx(1.0)
  for _ in range(3):
    obs, reward, terminated, truncated, info = env.step(actions.FORWARD)
    if terminated:
      break
  assert (reward, terminated, truncated, info["outcome"]) == (-1.0, True, False, "crashed")
  reward, steps, terminated, truncated, info = _episode(
      env, 2, lambda obs, info: actions.TAKEOFF if obs["prev_commands"][0] == 0 else actions.CW)
  assert (steps, terminated, truncated, info["outcome"], reward) == (100, False, True, "did_not_land", 0.0)
  with pytest.raises(RuntimeError, match="reset"):
    env.step(actions.CW)


def test_a_command_cost_is_paid_for_every_command():
  with gymnasium.make(envs.ENV_ID, command_cost=0.01, max_commands=5) as env:
    env.reset(seed=0)
    rewards = [env.step(actions.CW)[1] for _ in range(5)]  # turns before takeoff: refused, counted
  assert rewards == [-0.01] * 5


def test_two_environments_run_in_two_processes():
  vector = gymnasium.vector.AsyncVectorEnv([lambda: gymnasium.make(envs.ENV_ID)] * 2, context="spawn")
  try:
    obs, _ = vector.reset(seed=[0, 1])
    assert obs["image"].shape == (2, 120, 160, 1) and not np.array_equal(obs["image"][0], obs["image"][1])
    obs, rewards, terminated, truncated, _ = vector.step(np.array([actions.TAKEOFF, actions.TAKEOFF]))
    np.testing.assert_allclose(obs["sensors"][:, 0], 1.0, atol=1e-6)
    assert not terminated.any() and not truncated.any()
  finally:
    vector.close()


def test_the_example_flies_the_shipped_model_as_eval_does(tmp_path):
  import os
  import subprocess
  import sys
  root = __import__("pathlib").Path(__file__).resolve().parent.parent
  env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
  out = subprocess.run([sys.executable, str(root / "examples" / "fly_env.py"), "--rooms", "4"], capture_output=True,
                       text=True, env=env, timeout=300, check=True).stdout.splitlines()
  from tello_mj.models import SHIPPED_MODEL
  from train_jax.policy import ModelPolicy
  records = evaluate.run(evaluate.EvalConfig(flights=4), ModelPolicy(SHIPPED_MODEL))
  expected = {}
  for r in records:
    expected[r["outcome"]] = expected.get(r["outcome"], 0) + 1
  assert out[0] == f"shipped model, 4 rooms: {expected}"
  assert out[1] == "oracle (its optimal sets), 4 rooms: {'landed_on_platform': 4}"


def test_the_example_resets_the_recurrent_model_and_flies_each_room_as_eval_does():
  import importlib.util
  root = __import__("pathlib").Path(__file__).resolve().parent.parent
  spec = importlib.util.spec_from_file_location("fly_env", root / "examples" / "fly_env.py")
  example = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(example)
  from tello_mj.models import SHIPPED_MODEL
  from train_jax.policy import ModelPolicy, Policy
  model = Policy(SHIPPED_MODEL)
  act = lambda obs, info: model(obs["image"][..., 0], obs["sensors"], envs.decode_prev(obs["prev_commands"]))  # noqa: E731
  with gymnasium.make("tello_mj/TelloLand-v1") as env:
    flights = example.fly(env, act, 20, start=model.reset)
    model.reset()
    forgetful = example.fly(env, act, 20)  # its memory carried from room to room
  records = evaluate.run(evaluate.EvalConfig(flights=20), ModelPolicy(SHIPPED_MODEL))
  assert flights == [(r["outcome"], r["actions"]) for r in records]
  assert forgetful != flights and forgetful[0] == flights[0]


def test_without_gymnasium_the_module_says_how_to_install_it():
  import subprocess
  import sys
  code = "import sys; sys.modules['gymnasium'] = None; import tello_mj.envs"
  result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
  assert result.returncode == 1 and "pip install 'tello-mj[gym]'" in result.stderr
