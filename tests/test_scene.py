"""Random rooms: valid, deterministic, and faithful to scene.json."""

import json
import warnings

import mujoco
import numpy as np
import pytest

from tello_mj.sim import geometry, scene
from tello_mj.sim.config import RoomConfig


def _sample(seed, n=None):
  return scene.sample_scene(RoomConfig(), np.random.default_rng(seed), n)


@pytest.mark.parametrize("seed", range(50))
def test_scene_compiles_and_steps_without_warnings(seed):
  with warnings.catch_warnings():
    warnings.simplefilter("error")
    model = scene.build_spec(_sample(seed)).compile()
    data = mujoco.MjData(model)
    for _ in range(50):
      mujoco.mj_step(model, data)
  assert [w.number for w in data.warning] == [0] * len(data.warning)
  assert model.nmocap == 1 and model.camera("fpv").id >= 0


def test_sampling_respects_the_spec():
  room = RoomConfig()
  counts = []
  for seed in range(200):
    params = _sample(seed)
    counts.append(len(params.obstacles))
    half = room.platform_size / 2
    pad = geometry.footprint((params.platform.x, params.platform.y), (half, half), params.platform.yaw)
    assert (pad >= 0).all() and (pad[:, 0] <= room.size[0]).all() and (pad[:, 1] <= room.size[1]).all()
    start = scene._start_footprint(room, params.start)
    assert not geometry.polygons_overlap(start, pad)
    for o in params.obstacles:
      assert all(room.min_edge <= s <= room.max_edge for s in o.size)
      footprint = scene._obstacle_footprint(o)
      assert not geometry.polygons_overlap(footprint, pad)
      assert not geometry.polygons_overlap(footprint, start)
    greys = [o.grey for o in params.obstacles]
    assert len(set(greys)) == len(greys)
  assert min(counts) == 0 and max(counts) == 10


def test_fixed_obstacle_count():
  assert len(_sample(5, n=7).obstacles) == 7
  with pytest.raises(ValueError, match="0..10"):
    _sample(5, n=11)


def test_same_seed_same_scene_different_seed_different_scene():
  a, b, c = (json.dumps(scene.scene_to_dict(_sample(s))) for s in (7, 7, 8))
  assert a == b and a != c


def test_scene_json_round_trip_gives_identical_model(tmp_path):
  params = _sample(11)
  scene.save_scene(params, tmp_path / "scene.json")
  loaded = scene.load_scene(tmp_path / "scene.json")
  assert loaded == params
  xml_a, xml_b = scene.build_spec(params).to_xml(), scene.build_spec(loaded).to_xml()
  assert xml_a == xml_b
  model_a, model_b = scene.build_spec(params).compile(), scene.build_spec(loaded).compile()
  for field in ("geom_pos", "geom_quat", "geom_size", "geom_rgba", "body_pos", "body_quat"):
    np.testing.assert_array_equal(getattr(model_a, field), getattr(model_b, field))


def test_written_scene_xml_loads_in_plain_mujoco(tmp_path):
  params = _sample(12)
  spec = scene.build_spec(params)
  path = scene.write_mjcf(spec, tmp_path)
  plain = mujoco.MjModel.from_xml_path(str(path))
  model = spec.compile()
  assert plain.ngeom == model.ngeom and plain.ntex == model.ntex
  np.testing.assert_allclose(plain.geom_size, model.geom_size, atol=1e-5)
  np.testing.assert_allclose(plain.geom_pos, model.geom_pos, atol=1e-5)


def test_scene_json_of_another_version_is_refused(tmp_path):
  path = tmp_path / "scene.json"
  path.write_text(json.dumps({**scene.scene_to_dict(_sample(1)), "version": 99}))
  with pytest.raises(scene.SceneFileError, match="version 99"):
    scene.load_scene(path)
  path.write_text("{not json")
  with pytest.raises(scene.SceneFileError, match="not valid JSON"):
    scene.load_scene(path)


def test_version_1_scene_files_load_with_the_default_look_and_version_2_keeps_a_drawn_one(tmp_path):
  params = _sample(4)
  old = {k: v for k, v in scene.scene_to_dict(params).items() if k != "appearance"}
  path = tmp_path / "v1.json"
  path.write_text(json.dumps({**old, "version": 1}))  # as tello-mj wrote it before appearances
  loaded = scene.load_scene(path)
  assert loaded == params and loaded.appearance.is_default
  rng = np.random.default_rng(4)
  drawn = scene.sample_scene(RoomConfig(), rng, appearance="heldout")
  assert not drawn.appearance.is_default and drawn.appearance.family == "heldout"
  default = scene.sample_scene(RoomConfig(), np.random.default_rng(4))
  assert (drawn.platform, drawn.start, drawn.obstacles) == (default.platform, default.start, default.obstacles)
  scene.save_scene(drawn, tmp_path / "v2.json")
  assert scene.load_scene(tmp_path / "v2.json") == drawn
