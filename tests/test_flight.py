"""The one flight loop: its outputs byte for byte, stateful policies, and the rules that keep the
packages layered."""

import ast
import hashlib
import json
import os
import pathlib
import pickle
import subprocess
import sys

import h5py
import mujoco
import numpy as np
import pytest

from tello_mj import actions
from tello_mj.models import THESIS_MODEL
from tello_mj.pipeline import collect, dagger, dataset, evaluate, flight
from tello_mj.sim.rig import Rig
from train_jax.policy import ModelPolicy

ROOT = pathlib.Path(__file__).resolve().parent.parent

# sha256 (first 16 hex digits) of outputs: a 300-sample collection (seed 3), 50 naive samples (seed 2),
# 50 eval flights of the shipped model, 8 oracle and 8 random flights, and 6 flights of DAgger round 1
# flown by the shipped model. First recorded from the four separate loops this module replaced (the
# same bytes); recorded again when the labeller's search replaced the lattice BFS and when its map-guided search
# was staged (docs/decisions.md).
DIGESTS = {
    "collect/images": "c5406c0fd68267bf", "collect/sensors": "1e7959f38b6ac5da",
    "collect/prev_commands": "86abbe3eeca333bc", "collect/labels": "73146074775d987a",
    "collect/optimal": "7264908137a27856", "collect/flight": "6ebd5daabc037db8",
    "collect/flights": "032c3a03aca1296f", "naive/images": "2eceba3e1b458376",
    "naive/sensors": "08470b1f9000d4f9", "naive/prev_commands": "4d5fd5b95e40a26c",
    "naive/labels": "985802bd8d029440", "naive/optimal": "03312801161999bf",
    "naive/flight": "f234d0f65ba480ab", "naive/flights": "b4ad0b188a01b537",
    "eval/model": "ba9f2af5308cfa0b", "eval/oracle": "6ba49810174eea18",
    "eval/random": "994a635ebb1076f2", "dagger/images": "0e902903581dcd6f",
    "dagger/sensors": "c7557c66d8a48643", "dagger/prev_commands": "eff13b0d69ce6f8c",
    "dagger/labels": "fb4ad311311c1596", "dagger/optimal": "d9b2973193618450",
    "dagger/poses": "4569917e0bf5a4eb", "dagger/records": "23a04ffe044059ef",
}


def _digest(data: bytes) -> str:
  return hashlib.sha256(data).hexdigest()[:16]


def _records_digest(records) -> str:
  return _digest(json.dumps([{k: v for k, v in r.items() if k != "seconds"} for r in records],
                            sort_keys=True).encode())


# Pixels differ between MuJoCo releases (measured: 3.3.7 renders other bytes than 4.0.1, every other
# digest equal; 4.1.0 and 4.2.0 render the same bytes as 4.0.1), and so does whatever a model decides
# from them: those digests hold for these.
RENDERED_WITH = ("4.0.1", "4.1.0", "4.2.0")
FROM_PIXELS = {"collect/images", "naive/images", "eval/model"} | {k for k in DIGESTS if k.startswith("dagger/")}


def _version_2_table(flights: np.ndarray) -> np.ndarray:
  """A flights table as schema 2 wrote it (without `round` and `twin_of`, which collection leaves
  at 0 and -1), so that the digests recorded before schema 3 still hold."""
  assert (flights["round"] == 0).all() and (flights["twin_of"] == -1).all()
  old = np.zeros(len(flights), np.dtype([f for f in dataset.FLIGHT_FIELDS if f[0] not in ("round", "twin_of")]))
  for name in old.dtype.names:
    old[name] = flights[name]
  return old


def test_outputs_are_byte_for_byte_the_recorded_ones(tmp_path):
  got = {}
  for name, config in (("collect", collect.CollectConfig(samples=300, seed=3)),
                       ("naive", collect.CollectConfig(samples=50, method="naive", seed=2))):
    collect.run(config, tmp_path / f"{name}.h5")
    with h5py.File(tmp_path / f"{name}.h5", "r") as f:
      for key in ("images", "sensors", "prev_commands", "labels", "optimal", "flight"):
        got[f"{name}/{key}"] = _digest(f[key][:].tobytes())
      got[f"{name}/flights"] = _digest(_version_2_table(f["flights"][:]).tobytes())
  model = ModelPolicy(THESIS_MODEL, "fisheye")
  got["eval/model"] = _records_digest(evaluate.run(evaluate.EvalConfig(flights=50), model))
  got["eval/oracle"] = _records_digest(evaluate.run(evaluate.EvalConfig(flights=8), flight.OraclePolicy()))
  got["eval/random"] = _records_digest(evaluate.run(evaluate.EvalConfig(flights=8, seed=2),
                                                    flight.RandomPolicy(2)))
  with dagger.DaggerFlyer(dagger.DaggerConfig(rounds=2, samples_per_round=100), 1, model) as flyer:
    made = [flyer(k) for k in range(6)]
  for key in ("images", "sensors", "prev_commands", "labels", "optimal", "poses"):
    got[f"dagger/{key}"] = _digest(np.concatenate([getattr(m, key) for m in made]).tobytes())
  assert [m.record.pop("round") for m in made] == [1] * 6  # (a column since schema 3; the rest as recorded)
  got["dagger/records"] = _digest(json.dumps([m.record for m in made], sort_keys=True, default=float).encode())
  assert {k: v for k, v in got.items() if k not in FROM_PIXELS} == {
      k: v for k, v in DIGESTS.items() if k not in FROM_PIXELS}
  if mujoco.__version__ not in RENDERED_WITH:
    pytest.skip(f"pixel digests were recorded with MuJoCo {' and '.join(RENDERED_WITH)}, this is {mujoco.__version__}")
  assert got == DIGESTS


# Every pose the drone takes goes through these; 20,000 angles, of which numpy's AVX-512 loops
# round some to another last bit than the C library (measured: one yaw in 123 poses of the
# digests' DAgger flights). On a CPU without such loops both runs are the same run.
_GEOMETRY = """
import hashlib, numpy as np
from tello_mj.sim import geometry
parts = []
for yaw in np.random.default_rng(0).uniform(-8, 8, 20_000):
  quat = geometry.yaw_quat(yaw)
  parts += [quat, geometry.yaw_matrix(yaw), geometry.footprint((0.3, -1.2), (0.5, 0.25), yaw),
            [geometry.quat_yaw(quat), geometry.point_rect_distance((2.0, 1.0), (0.0, 0.0), (0.5, 0.25), yaw),
             *geometry.half_extent_xy((0.5, 0.25), yaw)]]
print(hashlib.sha256(b"".join(np.asarray(p, np.float64).tobytes() for p in parts)).hexdigest())
"""


def test_poses_are_the_same_bits_whichever_simd_loops_numpy_dispatches():
  from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
  simd = " ".join(k for k in __cpu_dispatch__ if __cpu_features__.get(k))
  digests = []
  for disabled in ("", simd):
    env = {**os.environ, "NPY_DISABLE_CPU_FEATURES": disabled}
    done = subprocess.run([sys.executable, "-c", _GEOMETRY], capture_output=True, text=True, timeout=120, env=env)
    assert done.returncode == 0, done.stderr
    digests.append(done.stdout.split()[-1])
  assert digests[0] == digests[1], f"geometry differs with numpy's {simd} loops off"


class Counter(flight.Policy):
  """A stateful policy: takes off, turns `turns` times, lands; its count lives across calls."""

  def __init__(self, turns: int):
    self.turns, self.calls, self.resets = turns, 0, 0

  def reset(self):
    self.calls, self.resets = 0, self.resets + 1

  def __call__(self, obs):
    self.calls += 1
    if self.calls == 1:
      return actions.TAKEOFF
    return actions.CW if self.calls <= 1 + self.turns else actions.LAND


def test_a_stateful_policy_is_reset_at_every_flight_and_logged_step_by_step():
  policy = Counter(turns=3)
  with Rig(evaluate.RoomConfig(), evaluate.DroneConfig(), evaluate.CameraConfig()) as rig:
    for index in range(2):
      params, _, _ = flight.solvable_scene(flight.evaluation_rng(0, index), rig, "t")
      log = flight.fly(rig, params, policy, max_commands=20, flight=index)
      assert log.ended == "landed" and policy.resets == index + 1
      assert log.actions.tolist() == [0, 3, 3, 3, 1] and log.accepted.all()
      assert log.images.shape == (5, 120, 160) and log.images[1].std() > 5
      assert log.prev_commands.tolist() == [[-1, -1], [0, -1], [3, 0], [3, 3], [3, 3]]
      assert log.sensors[:, 2].tolist() == [0, 1, 2, 3, 4]  # commands since takeoff
      yaws = log.poses[:, 3]
      np.testing.assert_allclose(np.diff(np.unwrap(yaws[1:5])), -actions.TURN_RAD, atol=1e-9)
      assert log.poses[0, 4] == 0 and log.poses[1, 4] == 1 and log.poses[-1, 4] == 0


def test_a_policy_that_gives_up_ends_the_flight_and_the_limit_ends_it_too():
  with Rig(evaluate.RoomConfig(), evaluate.DroneConfig(), evaluate.CameraConfig()) as rig:
    params, path, _ = flight.solvable_scene(flight.evaluation_rng(0, 0), rig, "t")
    log = flight.fly(rig, params, flight.PathPolicy(path[:3]), max_commands=10)
    assert log.ended == "abandoned" and log.actions.tolist() == path[:3]
    log = flight.fly(rig, params, flight.PathPolicy([actions.CW] * 9), max_commands=4,
                     keep_images=False)
    assert log.ended == "limit" and len(log) == 4 and log.images.shape == (0, 120, 160)


def test_policies_pickle_with_their_weights_and_act_the_same():
  model = ModelPolicy(THESIS_MODEL)
  copy = pickle.loads(pickle.dumps(model))
  rng = np.random.default_rng(0)
  images = rng.integers(0, 256, (4, 120, 160), np.uint8)
  sensors, prev = rng.uniform(0, 2, (4, 3)).astype(np.float32), rng.integers(-1, 5, (4, 2))
  np.testing.assert_array_equal(model.model.logits(images, sensors, prev), copy.model.logits(images, sensors, prev))
  assert copy.camera == model.camera and model.camera.preset == "fisheye"


def test_the_validation_stream_draws_other_rooms_than_the_test_stream():
  from tello_mj.sim import scene
  room = evaluate.RoomConfig()
  for k in range(5):
    test = scene.sample_scene(room, flight.evaluation_rng(0, k, "test"))
    validation = scene.sample_scene(room, flight.evaluation_rng(0, k, "validation"))
    collected = scene.sample_scene(room, flight.collection_rng(0, k))
    assert test != validation and validation != collected


def test_one_hot_of_previous_commands_matches_the_network_input():
  from train_jax import model
  prev = np.array([[-1, -1], [0, -1], [4, 2], [3, 3]])
  np.testing.assert_array_equal(actions.one_hot(prev), np.asarray(model.one_hot_prev(prev)))
  assert actions.sdk_command(actions.FORWARD) == "forward 20" and actions.sdk_command(actions.CCW) == "ccw 10"
  assert actions.sdk_command(actions.LAND) == "land"


# ----------------------------------------------------------------------------------------------
# Layering: read the sources, not the running modules.


def _imports(path: pathlib.Path) -> set[str]:
  names = set()
  for node in ast.walk(ast.parse(path.read_text())):
    if isinstance(node, ast.ImportFrom) and node.module:
      names.add(node.module)
    elif isinstance(node, ast.Import):
      names.update(a.name for a in node.names)
  return names


GROUPS = ("actions", "sim", "oracle", "pipeline", "envs", "sdk", "cli")  # each imports only those before it


def _group(module: str) -> str | None:
  parts = module.split(".")
  return parts[1] if parts[0] == "tello_mj" and len(parts) > 1 else None


def test_tello_mj_imports_train_jax_only_in_its_command_line_and_groups_import_one_way():
  for path in sorted((ROOT / "tello_mj").rglob("*.py")):
    own = path.relative_to(ROOT / "tello_mj").parts
    own_group = own[0].removesuffix(".py")  # a folder, or a top-level module (actions, envs)
    for module in _imports(path):
      if module.split(".")[0] == "train_jax" and module != "train_jax.config":  # (the config: no learning library)
        assert own_group == "cli", f"{path.relative_to(ROOT)} imports {module}"
      group = _group(module)
      if own_group in GROUPS and group in GROUPS:
        assert GROUPS.index(group) <= GROUPS.index(own_group), f"{path.relative_to(ROOT)} imports {module}"


def test_no_module_is_over_400_lines_and_the_action_names_are_defined_once():
  for path in list((ROOT / "tello_mj").rglob("*.py")) + list((ROOT / "train_jax").rglob("*.py")):
    assert len(path.read_text().splitlines()) <= 400, path.relative_to(ROOT)
  literal = ", ".join(f'"{name}"' for name in actions.NAMES)
  sources = [p for folder in ("tello_mj", "train_jax", "bench", "research")
             for p in (ROOT / folder).rglob("*.py")]
  holders = [p.relative_to(ROOT).as_posix() for p in sources if literal in p.read_text()]
  assert holders == ["tello_mj/actions.py"]
