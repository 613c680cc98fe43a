"""One compiled model that serves every scene: scenes are loaded by writing model arrays.

Compiling a scene costs ~9 ms and a render context for it ~80 ms (textures go to the GPU), more than
the ~20 frames a flight records. A Stage compiles once, with `RoomConfig.max_obstacles` obstacle
slots (unused ones parked below the floor) and the appearances' texture bank, and `load` writes
a scene's geom poses, sizes and colours, and its look (materials, tints, lights), into that model.
Tests hold a loaded Stage equal, array for array, to a fresh compile.
"""

import contextlib
import dataclasses

import mujoco
import numpy as np

from tello_mj.sim import appearance as looks
from tello_mj.sim import geometry, scene
from tello_mj.sim.config import RoomConfig


def _bounds(types: np.ndarray, sizes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
  """MuJoCo's bounding-sphere radius and local AABB (centre, half-extents) of boxes and cylinders."""
  is_box = types == mujoco.mjtGeom.mjGEOM_BOX
  radius = np.where(is_box, np.linalg.norm(sizes, axis=1), np.hypot(sizes[:, 0], sizes[:, 1]))
  half = np.where(is_box[:, None], sizes, np.stack([sizes[:, 0], sizes[:, 0], sizes[:, 1]], axis=1))
  return radius, np.concatenate([np.zeros_like(half), half], axis=1)


LOOK_REPEAT = {"floor": (6, 6), "ceiling": (3, 3), "walls": (2, 2), "obstacles": (1, 1)}  # texture repeats per m


def add_looks_bank(spec: mujoco.MjSpec) -> None:
  """The bank textures (`look_tex_i`), a material per surface class (`look_floor`, ...; texture and
  tint set when a look is loaded) and MAX_LIGHTS lights (`look_light_k`), inactive: a model with
  them renders the default look exactly as one without."""
  tex = mujoco.mjtTexture.mjTEXTURE_2D
  for i in range(len(looks.BANK)):
    grey = looks.texture(i)
    t = spec.add_texture(name=f"look_tex_{i}", type=tex, width=grey.shape[1], height=grey.shape[0], nchannel=3)
    t.data = np.repeat(grey[..., None], 3, axis=2).tobytes()
  for name, repeat in LOOK_REPEAT.items():
    spec.add_material(name=f"look_{name}", textures=["", "look_tex_0"], texrepeat=list(repeat), texuniform=True)
  for k in range(looks.MAX_LIGHTS):
    spec.worldbody.add_light(name=f"look_light_{k}", pos=[1.0, 1.0, 2.0], dir=[0, 0, -1], active=False,
                             type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, castshadow=False,
                             diffuse=[0.0, 0.0, 0.0])


class _LookArrays:
  """The model arrays a look changes, their default values, and how a look sets them."""

  FIELDS = ("geom_matid", "geom_rgba", "mat_rgba", "mat_texid", "light_active", "light_pos", "light_dir",
            "light_diffuse", "light_ambient")  # every model array `apply` writes (and the headlight)

  def __init__(self, model: mujoco.MjModel, room: RoomConfig):
    geom = lambda name: model.geom(name).id  # noqa: E731
    self.surfaces = {"floor": [geom("floor")], "ceiling": [geom("ceiling")],
                     "walls": [geom(f"wall_{side}") for side in "nsew"],
                     "obstacles": [geom(f"obstacle_{k}") for k in range(room.max_obstacles)]}
    self.geoms = np.concatenate([np.asarray(ids, int) for ids in self.surfaces.values()])
    self.default_matid = model.geom_matid[self.geoms].copy()
    self.materials = {name: model.material(f"look_{name}").id for name in self.surfaces}
    self.textures = np.array([model.texture(f"look_tex_{i}").id for i in range(len(looks.BANK))])
    self.marker = model.material("marker").id
    self.default_marker_rgba = model.mat_rgba[self.marker].copy()
    self.top = model.light("top").id
    self.lights = [model.light(f"look_light_{k}").id for k in range(looks.MAX_LIGHTS)]
    self.default_headlight = (model.vis.headlight.ambient.copy(), model.vis.headlight.diffuse.copy(),
                              int(model.vis.headlight.active))

  def apply(self, m: mujoco.MjModel, params: scene.SceneParams) -> None:
    """Sets the look of `params` (the default one: every array back to its compiled value); run after
    the geoms' rgba are written (obstacle tints multiply their greys)."""
    look = params.appearance
    m.geom_matid[self.geoms] = self.default_matid
    m.mat_rgba[self.marker] = self.default_marker_rgba
    m.light_active[self.top] = True
    m.light_active[self.lights] = False
    m.vis.headlight.ambient[:], m.vis.headlight.diffuse[:], m.vis.headlight.active = self.default_headlight
    if look.is_default:
      return
    drawn = dict(look.surfaces)  # (none: a look without its surfaces, appearance.without)
    for name, ids in self.surfaces.items():
      if name not in drawn:
        continue
      surface, mat = drawn[name], self.materials[name]
      m.mat_texid[mat, mujoco.mjtTextureRole.mjTEXROLE_RGB] = self.textures[surface.texture]
      m.mat_rgba[mat] = (*surface.rgb, 1.0)
      used = ids if name != "obstacles" else ids[:len(params.obstacles)]
      m.geom_matid[used] = mat
    if "obstacles" in drawn:
      for o, gid in zip(params.obstacles, self.surfaces["obstacles"]):  # each keeps its own shade
        m.geom_rgba[gid] = (*looks.obstacle_rgb(drawn["obstacles"].rgb, o.grey), 1.0)
    if "platform" in drawn:
      m.mat_rgba[self.marker] = (*drawn["platform"].rgb, 1.0)
    if not look.lights:  # (a look without its lights keeps the grey room's)
      return
    m.light_active[self.top] = False
    for light, lid in zip(look.lights, self.lights):
      m.light_active[lid] = True
      m.light_pos[lid], m.light_dir[lid] = light.pos, light.dir
      m.light_diffuse[lid] = (light.diffuse,) * 3
      m.light_ambient[lid] = (light.ambient,) * 3
    m.vis.headlight.active = 0  # the look's lights instead (each light costs a pass per pixel on CPUs)


class Stage:
  """A scene model and data to load scenes into; `model` and `data` stay the same objects."""

  def __init__(self, room: RoomConfig = RoomConfig()):
    self.room = room
    blank = scene.SceneParams(room=room, platform=scene.Pose2D(room.size[0] / 2, room.size[1] / 2, 0.0),
                              start=scene.Pose2D(0.3, 0.3, 0.0), obstacles=())
    spec = scene.build_spec(blank, slots=room.max_obstacles)
    add_looks_bank(spec)
    self.model = spec.compile()
    # Loading moves geoms without rebuilding the collision tree; the drone flies by ray casts.
    self.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    self.data = mujoco.MjData(self.model)
    geoms = scene.scene_geoms(blank, slots=room.max_obstacles)
    self._ids = np.array([self.model.geom(g.name).id for g in geoms])
    self._rgba_ids = np.array([self.model.geom(g.name).id for g in geoms if not g.material])
    self._types = self.model.geom_type[self._ids]
    self._tello = self.model.body("tello").id
    self._look = _LookArrays(self.model, room)
    self.params = None

  def load(self, params: scene.SceneParams) -> None:
    """Makes the model the scene `params`, with the drone landed at its start; resets the data."""
    if params.room != self.room:
      raise ValueError("the scene's room differs from the stage's; make a Stage for that room")
    geoms = scene.scene_geoms(params, slots=self.room.max_obstacles)
    m = self.model
    sizes = np.array([g.size for g in geoms])
    m.geom_pos[self._ids] = [g.pos for g in geoms]
    m.geom_quat[self._ids] = [g.quat for g in geoms]
    m.geom_size[self._ids] = sizes
    m.geom_rbound[self._ids], m.geom_aabb[self._ids] = _bounds(self._types, sizes)
    self._grey_rgba = np.array([g.rgba for g in geoms if not g.material])  # (a look tints the obstacles')
    m.geom_rgba[self._rgba_ids] = self._grey_rgba
    # The compiler flags geoms whose frame matches their body's, and kinematics then skips their
    # own quaternion; loaded geoms may turn, so they always use it (same result when they don't).
    m.geom_sameframe[self._ids] = mujoco.mjtSameFrame.mjSAMEFRAME_NONE
    self._look.apply(m, params)
    m.body_pos[self._tello] = scene.start_position(params)
    m.body_quat[self._tello] = geometry.yaw_quat(params.start.yaw)
    mujoco.mj_resetData(m, self.data)  # mocap poses start from body_pos and body_quat
    mujoco.mj_forward(m, self.data)
    self.params = params

  @contextlib.contextmanager
  def grey_look(self):
    """The loaded room in the grey room's look (the default one) while inside, the drone's state
    untouched: its twin for a model trained there (tello_mj.pipeline.teacher). The room's own look
    is back, array for array, afterwards."""
    m, headlight = self.model, self.model.vis.headlight
    saved = {name: getattr(m, name).copy() for name in _LookArrays.FIELDS}
    saved_headlight = (headlight.ambient.copy(), headlight.diffuse.copy(), int(headlight.active))
    m.geom_rgba[self._rgba_ids] = self._grey_rgba
    self._look.apply(m, dataclasses.replace(self.params, appearance=looks.Appearance()))
    try:
      yield
    finally:
      for name, value in saved.items():
        getattr(m, name)[:] = value
      headlight.ambient[:], headlight.diffuse[:], headlight.active = saved_headlight
