"""Room looks (tello_mj.sim.appearance): the default draws nothing, a seed gives one look, and the
held-out family shares no texture generator, colour or light layout with the random one."""

import dataclasses
import json

import numpy as np
import pytest

from tello_mj.sim import appearance
from tello_mj.sim.appearance import Appearance


def test_the_default_look_draws_nothing_from_the_rooms_generator():
  rng = np.random.default_rng(3)
  assert appearance.draw("default", rng).is_default
  assert rng.random() == np.random.default_rng(3).random()


def test_a_seed_gives_one_look_and_two_seeds_two():
  a = appearance.draw("random", np.random.default_rng(1))
  assert a == appearance.draw("random", np.random.default_rng(1))
  assert a != appearance.draw("random", np.random.default_rng(2))
  assert appearance.from_dict(json.loads(json.dumps(appearance.to_dict(a)))) == a  # scene.json round trip


def _draws(family: str, n: int = 400):
  rng = np.random.default_rng(0)
  return [appearance.draw(family, rng) for _ in range(n)]


def test_held_out_looks_share_no_texture_colour_or_light_layout_with_random_ones():
  import colorsys
  looks = {family: _draws(family) for family in ("random", "heldout")}
  textures = {f: {s.texture for a in looks[f] for name, s in a.surfaces if name != "platform"} for f in looks}
  assert all(a.surface("platform").texture == -1 for f in looks for a in looks[f])  # its marker stays
  assert textures["random"] and textures["heldout"] and not textures["random"] & textures["heldout"]
  assert textures["random"] <= set(appearance.bank_ids(appearance.RANDOM_GENERATORS))
  hues = {f: {appearance.hue_bin(360 * colorsys.rgb_to_hsv(*s.rgb)[0]) for a in looks[f] for _, s in a.surfaces}
          for f in looks}
  assert not hues["random"] & hues["heldout"]
  heights = {f: [li.pos[2] for a in looks[f] for li in a.lights] for f in looks}
  assert min(heights["random"]) > max(heights["heldout"])  # high lights vs low, side-on lights
  counts = {len(a.lights) for a in looks["random"]}
  assert counts == {1, 2, 3}
  for a in looks["random"] + looks["heldout"]:
    assert abs(a.tilt_deg) <= 5 and abs(a.fov_deg) <= 3 and not a.effects.identity
  blur = {f: [a.effects.blur for a in looks[f]] for f in looks}  # half the rooms sharp, the others up to MAX_BLUR
  assert max(blur["random"]) <= appearance.MAX_BLUR["random"] < max(blur["heldout"]) <= appearance.MAX_BLUR["heldout"]
  assert 0.3 < sum(b == 0 for b in blur["random"]) / len(blur["random"]) < 0.7


@pytest.mark.parametrize("texture_id", range(len(appearance.BANK)))
def test_bank_textures_are_fixed_patterns_with_contrast(texture_id):
  t = appearance.texture(texture_id)
  assert t.shape == (appearance.TEXTURE_SIZE,) * 2 and t.dtype == np.uint8
  np.testing.assert_array_equal(t, appearance.texture(texture_id))
  assert not t.flags.writeable  # (made once, shared by every stage)
  assert t.std() > 5 and t.min() >= 0.4 * 255  # a visible pattern, never black


def test_the_families_textures_are_the_ones_before_the_wide_bank():
  import hashlib
  made = b"".join(appearance.texture(i).tobytes() for i in range(appearance.FAMILY_BANK))
  assert appearance.FAMILY_BANK == 30 and len(appearance.BANK) == 30 + 30 + 48
  assert hashlib.sha256(made).hexdigest() == "68b879298341b7c837583743c74c9e11bfac9df1385f90a08e634f4b2dac01ce"
  assert appearance.bank_ids(appearance.RANDOM_GENERATORS) == list(range(18))  # random's draws as before
  wide = b"".join(appearance.texture(i).tobytes() for i in range(len(appearance.BANK)))
  assert hashlib.sha256(wide).hexdigest() == "f5ae83f0727e80a3b67484edb865598a5a4ccf9de55f9202a65662ce4f4a3b42"


def test_textures_of_the_wide_bank_are_drawn_when_a_look_asks_for_them_and_nothing_else_changes():
  wide = appearance.bank_ids(appearance.RANDOM_GENERATORS + appearance.EXTRA_GENERATORS, wide=True)
  held_out = set(appearance.bank_ids(appearance.HELDOUT_GENERATORS))
  assert len(wide) == 6 * appearance.WIDE_PER_GENERATOR and not set(wide) & held_out
  pairs = [(appearance.draw("random", np.random.default_rng(s), texture_ids=wide),
            appearance.draw("random", np.random.default_rng(s))) for s in range(100)]
  textures = [s.texture for v, _ in pairs for name, s in v.surfaces if name != "platform"]
  assert set(textures) <= set(wide) and sum(t >= appearance.FAMILY_BANK for t in textures) > 0.7 * len(textures)
  strip = lambda a: dataclasses.replace(a, surfaces=tuple((n, dataclasses.replace(s, texture=0))  # noqa: E731
                                                          for n, s in a.surfaces))
  assert all(strip(v) == strip(r) for v, r in pairs)  # every other draw is the family's


def test_a_mode_may_name_a_look_function_that_every_draw_imports(tmp_path, monkeypatch):
  (tmp_path / "my_looks.py").write_text(
      "from tello_mj.sim import appearance\n"
      "def heldout_twice(rng, room_size):\n"
      "  appearance.draw('heldout', rng, room_size)\n"
      "  return appearance.draw('heldout', rng, room_size)\n"
      "NOT_A_FUNCTION = 3\n")
  monkeypatch.syspath_prepend(str(tmp_path))
  rng, twice = np.random.default_rng(4), np.random.default_rng(4)
  appearance.draw("heldout", twice)
  assert appearance.draw("my_looks:heldout_twice", rng, (3.3, 3.3, 2.5)) == appearance.draw("heldout", twice)
  from tello_mj.sim import scene
  from tello_mj.sim.config import RoomConfig
  room = scene.sample_scene(RoomConfig(), np.random.default_rng(5), appearance="my_looks:heldout_twice")
  assert room.appearance.family == "heldout"
  for bad in ("my_looks:nothing", "no_such_module:draw", "my_looks:NOT_A_FUNCTION", ":"):
    with pytest.raises(ValueError, match="look function"):
      appearance.check_mode(bad)


def test_mixed_rooms_are_grey_or_random_half_each_and_never_held_out():
  looks = _draws("mixed")
  grey = [a for a in looks if a.is_default]
  assert 0.4 < len(grey) / len(looks) < 0.6 and all(a.family in ("default", "random") for a in looks)
  held_out = set(appearance.bank_ids(appearance.HELDOUT_GENERATORS))
  assert not {s.texture for a in looks for _, s in a.surfaces} & held_out
  assert looks == _draws("mixed")  # a seed gives the same rooms' looks
  drawn = [a for a in looks if not a.is_default]
  assert len({a.noise_seed for a in drawn}) == len(drawn)  # each random room its own look


def test_an_unknown_family_is_refused():
  with pytest.raises(ValueError, match="appearance must be one of"):
    appearance.draw("sepia", np.random.default_rng(0))
  with pytest.raises(ValueError):
    Appearance(family="sepia")


def test_a_look_renders_the_same_pixels_twice_and_another_seed_other_ones():
  from tello_mj import actions
  from tello_mj.sim import scene
  from tello_mj.sim.config import CameraConfig, DroneConfig, RoomConfig
  from tello_mj.sim.rig import Rig

  def frames(params, rig):
    rig.load(params)
    first = rig.camera.render(rig.stage.data)
    rig.drone.execute(actions.TAKEOFF)
    return np.stack([first, rig.camera.render(rig.stage.data)])

  rooms = {(f, s): scene.sample_scene(RoomConfig(), np.random.default_rng(s), appearance=f)
           for f in ("default", "random", "heldout") for s in (5, 6)}
  wide = appearance.bank_ids(appearance.EXTRA_GENERATORS, wide=True)
  for s in (5, 6):  # a random look, and the same with its textures from the wide bank's own generators
    for key, ids in (("narrow", None), ("wide", wide)):
      rooms[(key, s)] = dataclasses.replace(rooms[("random", s)], appearance=appearance.draw(
          "random", np.random.default_rng(s), texture_ids=ids))
  with Rig(RoomConfig(), DroneConfig(), CameraConfig()) as rig:
    shots = {key: frames(params, rig) for key, params in rooms.items()}
    again = frames(rooms[("random", 5)], rig)  # after other rooms: the look and its noise again
    plain = frames(rooms[("default", 5)], rig)
  np.testing.assert_array_equal(again, shots[("random", 5)])
  np.testing.assert_array_equal(plain, shots[("default", 5)])  # nothing of a drawn look stays behind
  for s in (5, 6):  # the same geometry, another look
    assert np.abs(shots[("random", s)].astype(int) - shots[("default", s)]).mean() > 10
    assert np.abs(shots[("heldout", s)].astype(int) - shots[("random", s)]).mean() > 10
    assert np.abs(shots[("wide", s)].astype(int) - shots[("narrow", s)]).mean() > 3  # its textures alone
  assert rooms[("random", 5)].appearance != rooms[("random", 6)].appearance


def test_a_look_without_a_part_renders_as_with_it_less_that_part_and_without_all_as_the_grey_room():
  from tello_mj.sim import scene
  from tello_mj.sim.config import CameraConfig, DroneConfig, RoomConfig
  from tello_mj.sim.rig import Rig

  room = RoomConfig()
  full = scene.sample_scene(room, np.random.default_rng(5), appearance="random")
  less = {parts: scene.sample_scene(room, np.random.default_rng(5), appearance="random", without=parts)
          for parts in (("jitter",), ("lights",), ("surfaces",), ("surfaces", "lights", "effects", "jitter"))}
  grey = scene.sample_scene(room, np.random.default_rng(5))
  for params in less.values():  # the same room: only the look changes
    assert (params.platform, params.start, params.obstacles) == (full.platform, full.start, full.obstacles)
  look = full.appearance
  assert less[("jitter",)].appearance == dataclasses.replace(look, tilt_deg=0.0, fov_deg=0.0)
  assert less[("lights",)].appearance.lights == () and less[("lights",)].appearance.surfaces == look.surfaces
  assert appearance.without(Appearance(), appearance.PARTS) == Appearance()
  blurred = dataclasses.replace(look, effects=dataclasses.replace(look.effects, blur=1.0, jpeg_quality=30))
  sharp = appearance.without(blurred, ("blur", "tone"))
  assert sharp.effects == dataclasses.replace(blurred.effects, blur=0.0, exposure=1.0, gamma=1.0)
  assert sharp.surfaces == look.surfaces and appearance.without(blurred, ("effects",)).effects.identity
  with pytest.raises(ValueError, match="a look's parts are"):
    appearance.without(look, ("sky",))
  with Rig(room, DroneConfig(), CameraConfig()) as rig:
    def frame(params):
      rig.load(params)
      return rig.camera.render(rig.stage.data).astype(int)
    shots = {parts: frame(params) for parts, params in less.items()}
    full_shot, grey_shot = frame(full), frame(grey)
  np.testing.assert_array_equal(shots[("surfaces", "lights", "effects", "jitter")], grey_shot)
  for parts in (("jitter",), ("lights",), ("surfaces",)):
    assert np.abs(shots[parts] - full_shot).mean() > 2, parts  # each part shows
    assert np.abs(shots[parts] - grey_shot).mean() > 2, parts  # and the rest of the look stays


@pytest.mark.parametrize("preset", ["fisheye", "fisheye-true"])
def test_a_rooms_grey_twin_renders_as_the_grey_room_and_leaves_the_rooms_own_look_as_it_was(preset):
  from tello_mj import actions
  from tello_mj.sim import scene
  from tello_mj.sim.config import CameraConfig, DroneConfig, RoomConfig
  from tello_mj.sim.rig import Rig

  room = RoomConfig()
  looks = {f: scene.sample_scene(room, np.random.default_rng(5), appearance=f) for f in ("default", "heldout")}
  assert looks["heldout"].appearance.lights and looks["heldout"].appearance.tilt_deg != 0.0

  def flown(rig, params):
    rig.load(params)
    rig.drone.execute(actions.TAKEOFF)
    rig.drone.execute(actions.CW)

  with Rig(room, DroneConfig(), CameraConfig(preset=preset)) as rig:
    flown(rig, looks["default"])
    grey = rig.camera.render(rig.stage.data)
    np.testing.assert_array_equal(rig.render_grey(), grey)  # a grey room is its own twin
    flown(rig, looks["heldout"])
    own, own_lit = rig.camera.render(rig.stage.data), rig.camera.render(rig.stage.data, effects=False)
    twin = rig.render_grey()
    after, after_lit = rig.camera.render(rig.stage.data), rig.camera.render(rig.stage.data, effects=False)
    flown(rig, looks["heldout"])  # the same room again: its noise stream from the start
    own_again, _ = rig.camera.render(rig.stage.data), rig.render_grey()
    after_again = rig.camera.render(rig.stage.data)
  np.testing.assert_array_equal(twin, grey)  # the same state as the grey room shows it
  assert np.abs(own.astype(int) - grey).mean() > 10  # (the room's own look is far from it)
  np.testing.assert_array_equal(own_again, own)
  np.testing.assert_array_equal(after_again, after)  # a twin between frames draws none of their noise
  np.testing.assert_array_equal(after_lit, own_lit)  # the look's surfaces, lights and jitter are back


def test_collect_eval_and_gen_scene_take_the_appearance_and_a_seed_gives_the_same_data_on_any_workers(tmp_path):
  import h5py

  from tello_mj import cli
  from tello_mj.pipeline import collect
  assert "appearance" not in collect.CollectConfig(samples=5).to_dict()  # older files resume as before
  images = {}
  for name, args in (("default", []), ("random", ["--appearance", "random"]),
                     ("random2", ["--appearance", "random", "--workers", "2"])):
    out = tmp_path / f"{name}.h5"
    assert cli.main(["collect", "--samples", "40", "--out", str(out), "--single-labels", *args]) == 0
    with h5py.File(out, "r") as f:
      images[name] = f["images"][:]
      assert json.loads(f.attrs["config"]).get("appearance", "default") == name.rstrip("2")
  np.testing.assert_array_equal(images["random"], images["random2"])  # the same looks on two workers
  n = min(len(images["default"]), len(images["random"]))
  assert np.abs(images["random"][:n].astype(int) - images["default"][:n]).mean() > 10
  assert cli.main(["eval", "--policy", "oracle", "--flights", "2", "--appearance", "heldout",
                   "--out", str(tmp_path / "eval")]) == 0
  records = json.loads((tmp_path / "eval" / "flights.json").read_text())
  assert [r["appearance"] for r in records] == ["heldout"] * 2
  assert [r["outcome"] for r in records] == ["landed_on_platform"] * 2  # the oracle flies any look
  assert cli.main(["eval", "--policy", "oracle", "--flights", "2", "--appearance", "mixed",
                   "--out", str(tmp_path / "mixed")]) == 0
  records = json.loads((tmp_path / "mixed" / "flights.json").read_text())
  assert [r["appearance"] for r in records] == ["mixed"] * 2  # a report redraws the rooms from it
  assert cli.main(["eval", "--flights", "2", "--appearance", "sepia", "--out", str(tmp_path / "bad")]) == 2
  assert not (tmp_path / "bad").exists()
  for family in ("default", "heldout"):
    assert cli.main(["gen-scene", "--seed", "3", "--appearance", family, "--out", str(tmp_path / family)]) == 0
  saved = json.loads((tmp_path / "heldout" / "scene.json").read_text())
  assert saved["version"] == 2 and saved["appearance"]["family"] == "heldout"
  import cv2
  views = [cv2.imread(str(tmp_path / f / "view.png"), cv2.IMREAD_GRAYSCALE) for f in ("default", "heldout")]
  assert np.abs(views[0].astype(int) - views[1]).mean() > 10


def test_a_model_card_names_the_looks_of_its_training_rooms(tmp_path):
  from tello_mj.pipeline import collect, dagger, dataset
  for config, looks in ((collect.CollectConfig(samples=10).to_dict(), "default"),
                        (collect.CollectConfig(samples=10, appearance="random").to_dict(), "random"),
                        ({"dagger": dagger.DaggerConfig(rounds=1, samples_per_round=9).identity()}, "default"),
                        ({"dagger": dagger.DaggerConfig(rounds=1, samples_per_round=9, appearance="heldout")
                          .identity()}, "heldout")):
    path = tmp_path / f"{len(list(tmp_path.iterdir()))}.h5"
    with dataset.DatasetWriter(path, config, (120, 160)):
      pass
    with dataset.Dataset(path) as data:
      assert data.appearance == looks
