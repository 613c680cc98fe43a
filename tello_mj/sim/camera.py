"""The drone camera: the thesis's five presets, a true fisheye, and an off-screen grey renderer.

The scene holds one camera, `fpv`, at the front of the Tello. A preset sets its tilt and field of
view at render time, so one scene serves every preset. The `half` preset stacks a bottom view (upper
half of the image) over a front view (lower half), like a mirror in front of the lens. The thesis's
`fisheye` is a 150 deg *pinhole* view, which no lens makes; `fisheye-true` is an equidistant
fisheye (image radius = f * angle off the axis) of the same 150 deg diagonal, made from five cube
faces of 90 deg rendered side by side and remapped (`cv2.remap`) through tables computed once.
"""

import contextlib
import dataclasses
import math

import cv2
import mujoco
import numpy as np

from tello_mj.sim import effects as effect
from tello_mj.sim import gl
from tello_mj.sim.appearance import Appearance
from tello_mj.sim.config import CameraConfig
from tello_mj.sim.effects import CameraEffects
from tello_mj.sim.gl import GL_HELP

ASPECT_H_OVER_D = 0.6  # image height over image diagonal for 4:3


class RenderError(RuntimeError):
  """No OpenGL context could be made, or the requested image does not fit the framebuffer."""


def vfov_from_dfov(dfov_deg: float, h_over_d: float = ASPECT_H_OVER_D) -> float:
  """Vertical field of view (deg) from the diagonal one (deg): 2 atan((h/d) tan(DFOV/2))."""
  return math.degrees(2 * math.atan(h_over_d * math.tan(math.radians(dfov_deg) / 2)))


@dataclasses.dataclass(frozen=True)
class View:
  """One pinhole view: tilt below the horizon (deg) and diagonal field of view (deg)."""

  tilt_deg: float
  dfov_deg: float

  @property
  def vfov_deg(self) -> float:
    return vfov_from_dfov(self.dfov_deg)


FRONT = View(10.0, 82.6)
BOTTOM = View(90.0, 82.6)

# Each preset is a list of views stacked top to bottom, each filling an equal band of the image.
PRESETS: dict[str, tuple[View, ...]] = {
    "front": (FRONT,),
    "bottom": (BOTTOM,),
    "diagonal": (View(45.0, 82.6),),
    "half": (BOTTOM, FRONT),
    "fisheye": (View(10.0, 150.0),),
}


FISHEYES = {"fisheye-true": View(10.0, 150.0)}  # equidistant lenses: tilt and diagonal field of view
FACE = 128  # px: the cube faces a true fisheye is remapped from (about its centre's resolution at 160x120)
# Cube faces in the camera frame (x right, y up, looking along -z): front, right, left, up, down.
FACES = tuple(np.array(m, float).T for m in (
    [[1, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], [[0, 0, -1], [0, 1, 0], [1, 0, 0]],
    [[1, 0, 0], [0, 0, 1], [0, -1, 0]], [[1, 0, 0], [0, 0, -1], [0, 1, 0]]))


def check_preset(name: str) -> tuple[View, ...]:
  if name in FISHEYES:
    return (FISHEYES[name],)
  if name not in PRESETS:
    raise ValueError(f"unknown camera preset {name!r}; choose one of {', '.join([*PRESETS, *FISHEYES])}")
  return PRESETS[name]


def fisheye_maps(width: int, height: int, dfov_deg: float, face: int = FACE) -> tuple[np.ndarray, np.ndarray]:
  """cv2.remap tables from the five faces side by side ((face, 5 face) image, FACES order) to a
  (height, width) equidistant fisheye whose diagonal spans `dfov_deg`."""
  v, u = np.mgrid[0:height, 0:width].astype(np.float64)
  dx, dy = u + 0.5 - width / 2, v + 0.5 - height / 2
  f = math.hypot(width, height) / 2 / math.radians(dfov_deg / 2)  # px per rad
  theta, phi = np.hypot(dx, dy) / f, np.arctan2(dy, dx)
  d = np.stack([np.sin(theta) * np.cos(phi), -np.sin(theta) * np.sin(phi), -np.cos(theta)], axis=-1)
  q = np.stack([d @ r for r in FACES])  # (5, h, w, 3): the direction in each face's frame
  k = np.argmax(-q[..., 2], axis=0)  # the face it looks most straight into
  q = np.take_along_axis(q, k[None, ..., None], axis=0)[0]
  x, y = q[..., 0] / -q[..., 2], q[..., 1] / -q[..., 2]  # in [-1, 1] on a 90 deg face
  map_x = k * face + (x + 1) / 2 * face - 0.5
  map_y = (1 - y) / 2 * face - 0.5
  return map_x.astype(np.float32), map_y.astype(np.float32)


def tilt_matrix(tilt_deg: float) -> np.ndarray:
  """(3, 3) camera frame in the drone frame: columns are the camera x, y, z axes.

  MuJoCo cameras look along -z with +y up; the drone looks along +x with +z up. Tilting down by
  `tilt_deg` turns the view direction towards -z.
  """
  t = math.radians(tilt_deg)
  x = np.array([0.0, -1.0, 0.0])
  y = np.array([math.sin(t), 0.0, math.cos(t)])
  z = np.cross(x, y)
  return np.stack([x, y, z], axis=1)


def band_fovy(vfov_deg: float, bands: int) -> float:
  """Vertical FOV (deg) of the central 1/bands of a view: keeps its horizontal FOV."""
  return math.degrees(2 * math.atan(math.tan(math.radians(vfov_deg) / 2) / bands))


class Camera:
  """Off-screen renderer of the drone camera. Use as a context manager; it owns a GL context.

  Args:
    model: a scene model with a camera named `fpv`.
    config: preset and output size.
    share: another Camera whose GL context and render context this one draws with (it must stay
      open while this one renders): for a model compiled from the same MJCF, whose textures and
      meshes are the same, written by a Stage. Switching between GL contexts costs about as much
      as the frame itself, so rigs flown side by side (tello_mj.pipeline.lockstep) share one.
  """

  def __init__(self, model: mujoco.MjModel, config: CameraConfig = CameraConfig(), share: "Camera | None" = None):
    self.views = check_preset(config.preset)
    self.config = config
    w, h = config.width, config.height
    if w <= 0 or h <= 0 or h % len(self.views):
      raise ValueError(f"image size {w}x{h} must be positive and split into {len(self.views)} bands")
    buf_w, buf_h = model.vis.global_.offwidth, model.vis.global_.offheight
    self._fisheye = config.preset in FISHEYES
    need_w, need_h = (len(FACES) * FACE, FACE) if self._fisheye else (w, h)
    if need_w > buf_w or need_h > buf_h or w > buf_w or h > buf_h:
      raise RenderError(f"image {w}x{h} exceeds the off-screen framebuffer {buf_w}x{buf_h}; "
                        f"set <visual><global offwidth='{max(w, need_w)}' offheight='{max(h, need_h)}'/></visual>")
    self._model = model
    # MuJoCo scales the clipping planes by the model extent.
    model.vis.map.znear = config.near / model.stat.extent
    model.vis.map.zfar = config.far / model.stat.extent
    self._cam_id = model.camera("fpv").id
    self._body_id = model.cam_bodyid[self._cam_id]
    self._bands = self._band_views(0.0, 0.0)
    self._plain = self._bands, getattr(self, "_maps", None)  # the preset's own view (`plain`)
    self._effects, self._noise, self._field = CameraEffects(), None, None
    self._owner = share  # None: this camera owns its contexts
    if share is not None:
      if (share.config.width, share.config.height) != (w, h) or (share._model.ntex, share._model.nmesh) != (
          model.ntex, model.nmesh) or share._gl is None:
        raise ValueError("a camera can share only an open camera of the same size and model")
      self._gl, self._context = share._gl, share._context
    else:
      try:
        self._gl = gl.context_class()(w, h)
        self._gl.make_current()
        self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
      except gl.GLUnavailable as e:  # (its message says what was tried)
        raise RenderError(str(e)) from None
      except Exception as e:  # The GL backends raise many types; all mean the same to a user.
        raise RenderError(f"{GL_HELP} ({type(e).__name__}: {e})") from e
      mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
    self._scene = mujoco.MjvScene(model, maxgeom=model.ngeom + 16)
    self._option = mujoco.MjvOption()
    self._option.geomgroup[:] = [1, 1, 0, 0, 0, 0]  # world only: not the drone's own geoms
    self._camera = mujoco.MjvCamera()
    self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
    self._camera.fixedcamid = self._cam_id
    self._rect = mujoco.MjrRect(0, 0, need_w, need_h)
    self._rgb = np.empty((need_h, need_w, 3), np.uint8)
    self._cam_pos = model.cam_pos[self._cam_id].copy()
    self._fovy = float(model.cam_fovy[self._cam_id])

  def _band_views(self, tilt_deg: float, fov_deg: float) -> list:
    """(rotation, fovy, viewport) per band of the preset (per cube face of a true fisheye, whose
    remap tables it sets), with a mount's extra tilt and field of view."""
    w, h = self.config.width, self.config.height
    if self._fisheye:
      view = self.views[0]
      self._maps = fisheye_maps(w, h, view.dfov_deg + fov_deg)
      axis = tilt_matrix(view.tilt_deg + tilt_deg)
      return [(axis @ face, 90.0, mujoco.MjrRect(k * FACE, 0, FACE, FACE)) for k, face in enumerate(FACES)]
    band_h = h // len(self.views)
    return [(tilt_matrix(v.tilt_deg + tilt_deg), band_fovy(v.vfov_deg + fov_deg, len(self.views)),
             mujoco.MjrRect(0, h - (k + 1) * band_h, w, band_h)) for k, v in enumerate(self.views)]

  def set_look(self, look: Appearance) -> None:
    """Renders the next frames with a room's camera effects and mount jitter (tello_mj.sim.
    appearance); its noise starts again from the look's seed, so a room's frames repeat."""
    self._bands = self._band_views(look.tilt_deg, look.fov_deg)
    self._effects = look.effects
    self._noise = np.random.default_rng([look.noise_seed, 0x0E1])
    h, w = self.config.height, self.config.width
    noise = look.effects.noise
    self._field = effect.noise_field((h + h // 4, w + w // 4), self._noise, noise) if noise > 0 else None

  @contextlib.contextmanager
  def plain(self):
    """Renders without the look's camera effects and mount jitter while inside (the preset's own
    view, as the grey room has it); the look's noise stream is not drawn from."""
    kept = self._bands, self._effects, getattr(self, "_maps", None)
    (self._bands, self._maps), self._effects = self._plain, CameraEffects()
    try:
      yield
    finally:
      self._bands, self._effects, self._maps = kept

  def render_rgb(self, data: mujoco.MjData, effects: bool = True) -> np.ndarray:
    """(H, W, 3) uint8 image of the drone camera; `data` needs current body poses (mj_kinematics).
    `effects`: with the look's camera effects (`set_look`; none by default)."""
    if self._gl is None or (self._owner is not None and self._owner._gl is None):
      raise RenderError("render called after close")
    self._gl.make_current()
    mujoco.mj_camlight(self._model, data)  # lights follow their bodies; kinematics may not have run it
    body_rot = data.xmat[self._body_id].reshape(3, 3)
    body_pos = data.xpos[self._body_id]
    try:
      for local_rot, fovy, rect in self._bands:
        # A fixed camera takes its pose from data and its fovy from the model: set both per band.
        data.cam_xpos[self._cam_id] = body_pos + body_rot @ self._cam_pos
        data.cam_xmat[self._cam_id] = (body_rot @ local_rot).ravel()
        self._model.cam_fovy[self._cam_id] = fovy
        mujoco.mjv_updateScene(self._model, data, self._option, None, self._camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        mujoco.mjr_render(rect, self._scene, self._context)
    finally:
      self._model.cam_fovy[self._cam_id] = self._fovy
    mujoco.mjr_readPixels(self._rgb, None, self._rect, self._context)
    image = self._rgb[::-1].copy()
    if self._fisheye:
      image = cv2.remap(image, *self._maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return self._with_effects(image) if effects else image

  def render(self, data: mujoco.MjData, effects: bool = True) -> np.ndarray:
    """(H, W) uint8 grey image of the drone camera (the model divides by 255); the look's effects
    act on the grey image (a third of the work of the RGB one)."""
    grey = cv2.cvtColor(self.render_rgb(data, effects=False), cv2.COLOR_RGB2GRAY)
    return self._with_effects(grey, self._field) if effects else grey

  def _with_effects(self, image: np.ndarray, field: np.ndarray | None = None) -> np.ndarray:
    return image if self._effects.identity else effect.apply(image, self._effects, self._noise, field)

  def close(self) -> None:
    if self._owner is not None:  # the contexts are the owner's to free
      self._gl = self._context = None
    if self._gl is not None:
      self._gl.make_current()
      self._context.free()
      self._gl.free()
      self._gl = None

  def __enter__(self) -> "Camera":
    return self

  def __exit__(self, *exc) -> None:
    self.close()
