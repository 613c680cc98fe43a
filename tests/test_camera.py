"""Camera presets and off-screen rendering. No skips: CI has EGL, and a missing GL must fail."""

import math
import os

import mujoco
import numpy as np
import pytest
from conftest import make_scene

from tello_mj.sim import camera, scene
from tello_mj.sim.config import CameraConfig, DroneConfig, RoomConfig
from tello_mj.sim.drone import Drone
from tello_mj.sim.rig import Rig

DARK = 40  # grey level below which only the marker's black rings fall in an obstacle-free room
SEEN = 30  # dark pixels that make the marker visible (it covers ~20 x 12 px from 1.4 m away)


def _hover(platform_xy, offset, fly_cm=0):
  """An empty room, the drone taken off at `offset` from the platform, facing +x, then `fly_cm` on."""
  px, py = platform_xy
  _, model, data = make_scene(start=(px + offset[0], py + offset[1], 0.0), platform=(px, py, 0.0))
  drone = Drone(model, data)
  assert drone.takeoff()
  if fly_cm:
    assert drone.forward(fly_cm)
  return model, data, drone


def _dark_pixels(preset, model, data):
  with camera.Camera(model, CameraConfig(preset=preset)) as cam:
    image = cam.render(data)
  assert image.shape == (120, 160) and image.dtype == np.uint8
  return int((image < DARK).sum())


def test_vfov_from_dfov():
  assert camera.vfov_from_dfov(82.6) == pytest.approx(55.59, abs=0.01)
  assert camera.vfov_from_dfov(150.0) == pytest.approx(131.87, abs=0.01)
  assert camera.PRESETS["fisheye"][0].vfov_deg == pytest.approx(131.87, abs=0.01)
  assert [v.tilt_deg for v in camera.PRESETS["half"]] == [90.0, 10.0]


def test_platform_seen_by_fisheye_from_one_metre_ahead():
  # The drone hovers 1 m above the floor, 1 m before the platform centre, facing it (+x).
  model, data, drone = _hover((2.2, 1.65), (-1.0, 0.0))
  assert math.isclose(drone.position[2] - scene.TELLO_HALF[2], 1.0)
  assert _dark_pixels("fisheye", model, data) > SEEN
  # Facing away, the fisheye does not see it either: the pixels come from the marker.
  drone.cw(180)
  assert _dark_pixels("fisheye", model, data) == 0


def test_platform_not_seen_by_front_camera_from_directly_above():
  model, data, drone = _hover((1.65, 1.65), (-0.5, 0.0), fly_cm=50)
  np.testing.assert_allclose(drone.position[:2], [1.65, 1.65])
  assert _dark_pixels("front", model, data) == 0
  assert _dark_pixels("bottom", model, data) > 1000  # ...while it fills a tenth of the bottom view


def test_half_preset_stacks_bottom_over_front():
  model, data, _ = _hover((1.65, 1.65), (-0.5, 0.0), fly_cm=50)
  with camera.Camera(model, CameraConfig(preset="half")) as cam:
    half = cam.render(data).astype(float)
  with camera.Camera(model, CameraConfig(preset="bottom")) as cam:
    bottom = cam.render(data).astype(float)
  with camera.Camera(model, CameraConfig(preset="front")) as cam:
    front = cam.render(data).astype(float)
  # Each band is the central half of the full view: compare with those rows.
  assert np.abs(half[:60] - bottom[30:90]).mean() < 3.0
  assert np.abs(half[60:] - front[30:90]).mean() < 3.0
  assert np.abs(half[:60] - half[60:]).mean() > 10.0


def test_same_scene_same_pixels_other_scene_other_pixels():
  def view(seed):
    params = scene.sample_scene(RoomConfig(), np.random.default_rng(seed))
    model = scene.build_spec(params).compile()
    data = mujoco.MjData(model)
    Drone(model, data).takeoff()
    with camera.Camera(model) as cam:
      return cam.render(data)
  a, b, c = view(3), view(3), view(4)
  np.testing.assert_array_equal(a, b)
  assert np.abs(a.astype(int) - c).mean() > 5
  assert 30 < a.mean() < 230 and a.std() > 10  # a real picture, not a blank frame


def test_other_sizes_and_clear_errors(empty_room):
  _, model, data = empty_room
  with camera.Camera(model, CameraConfig(width=320, height=240)) as cam:
    assert cam.render(data).shape == (240, 320)
    assert cam.render_rgb(data).shape == (240, 320, 3)
  with pytest.raises(camera.RenderError, match="offwidth"):
    camera.Camera(model, CameraConfig(width=1280, height=960))
  with pytest.raises(ValueError, match="unknown camera preset 'wide'"):
    camera.Camera(model, CameraConfig(preset="wide"))
  cam = camera.Camera(model)
  cam.close()
  with pytest.raises(camera.RenderError, match="after close"):
    cam.render(data)


def test_rig_renders_its_stage_and_frees_the_camera_on_exit():
  params = scene.sample_scene(RoomConfig(), np.random.default_rng(3))
  with Rig(RoomConfig(), DroneConfig(), CameraConfig()) as rig:
    rig.stage.load(params)
    rig.drone.reset(scene.start_position(params), params.start.yaw)
    assert rig.drone.takeoff()
    image = rig.camera.render(rig.drone.data)
    assert image.shape == (120, 160) and image.std() > 5  # a room, not a blank frame
  with pytest.raises(camera.RenderError, match="after close"):
    rig.camera.render(rig.drone.data)


def test_the_true_fisheye_is_equidistant_over_the_cube_faces():
  f_px = math.hypot(160, 120) / 2 / math.radians(75)  # 150 deg diagonal
  map_x, map_y = camera.fisheye_maps(160, 120, 150.0)
  face = camera.FACE
  # The axis: the front face's centre. (Pixel centres: the output's centre lies between pixels.)
  assert (map_x[59:61, 79:81].mean(), map_y[59:61, 79:81].mean()) == pytest.approx((face / 2 - 0.5,) * 2, abs=0.6)
  for theta_deg, want_face, want_x in ((30, 0, math.tan(math.radians(30))), (60, 1, -math.tan(math.radians(30)))):
    u = 80 + f_px * math.radians(theta_deg) - 0.5  # a pixel that far right of the axis, on the middle row
    col = np.interp(u, np.arange(160), (map_x[59] + map_x[60]) / 2)
    assert int(col // face) == want_face
    assert (col % face + 0.5) / face * 2 - 1 == pytest.approx(want_x, abs=0.02)
  assert map_x.min() >= -0.5 and map_x.max() <= 5 * face and map_y.min() >= -0.5 and map_y.max() <= face


def test_the_true_fisheye_renders_a_curved_view_of_the_same_room():
  from tello_mj import actions
  params = scene.sample_scene(RoomConfig(), np.random.default_rng(2))
  shots = {}
  for preset in ("fisheye", "fisheye-true"):
    with Rig(RoomConfig(), DroneConfig(), CameraConfig(preset=preset)) as rig:
      rig.load(params)
      rig.drone.execute(actions.TAKEOFF)
      shots[preset] = rig.camera.render(rig.stage.data)
  true = shots["fisheye-true"]
  assert true.shape == (120, 160) and true.dtype == np.uint8 and true.std() > 10
  assert np.abs(true.astype(int) - shots["fisheye"]).mean() > 5  # another projection of the same view


def test_rigs_that_share_a_gl_context_render_their_own_rooms_as_a_camera_of_their_own_does():
  rng = np.random.default_rng(4)
  config = (RoomConfig(), DroneConfig(), CameraConfig(preset="fisheye"))
  rooms = [scene.sample_scene(RoomConfig(), rng, appearance="random") for _ in range(3)]
  with Rig(*config) as owner, Rig(*config, share=owner) as a, Rig(*config, share=owner) as b, Rig(*config) as alone:
    for rig, params in zip((owner, a, b), rooms):
      rig.load(params)
    frames = [rig.camera.render(rig.stage.data) for rig in (owner, a, b, a)]  # in turns: no state carried over
    for params, frame in zip(rooms, frames):
      alone.load(params)
      np.testing.assert_array_equal(frame, alone.camera.render(alone.stage.data))
    alone.load(rooms[1])
    alone.camera.render(alone.stage.data)  # a's first frame (the look's noise stream moves on)
    np.testing.assert_array_equal(frames[3], alone.camera.render(alone.stage.data))
    assert len({f.tobytes() for f in frames[:3]}) == 3
    with pytest.raises(ValueError, match="same size"):
      Rig(RoomConfig(), DroneConfig(), CameraConfig(preset="fisheye", width=80, height=60), share=owner)
    owner.close()
    with pytest.raises(camera.RenderError, match="after close"):
      a.camera.render(a.stage.data)


def test_with_no_backend_named_and_no_display_the_first_camera_probes_and_says_what_to_set(monkeypatch):
  from tello_mj.sim import gl
  tried = []
  monkeypatch.setattr(gl, "_chosen", None)
  monkeypatch.setattr(gl, "_works", lambda backend: tried.append(backend) or False)
  for name in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY"):
    monkeypatch.delenv(name, raising=False)
  with pytest.raises(camera.RenderError, match="set MUJOCO_GL") as error:
    camera.Camera(scene.build_spec(scene.sample_scene(RoomConfig(), np.random.default_rng(0))).compile())
  assert tried == ["egl", "osmesa"] and "there is no display" in str(error.value)
  monkeypatch.setattr(gl, "_works", lambda backend: backend == "egl")  # (the one this process already has)
  assert gl.context_class().__module__ == "mujoco.egl" and os.environ["MUJOCO_GL"] == "egl"
