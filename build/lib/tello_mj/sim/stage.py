"""One compiled model that serves every scene: scenes are loaded by writing model arrays.

Compiling a scene costs ~9 ms and a render context for it ~80 ms (textures go to the GPU), more than
the ~20 frames a flight records. A Stage compiles once, with `RoomConfig.max_obstacles` obstacle
slots (unused ones parked below the floor), and `load` writes a scene's geom poses, sizes and
colours into that model. Tests hold a loaded Stage equal, array for array, to a fresh compile.
"""

import mujoco
import numpy as np

from tello_mj.sim import geometry, scene
from tello_mj.sim.config import RoomConfig


def _bounds(types: np.ndarray, sizes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
  """MuJoCo's bounding-sphere radius and local AABB (centre, half-extents) of boxes and cylinders."""
  is_box = types == mujoco.mjtGeom.mjGEOM_BOX
  radius = np.where(is_box, np.linalg.norm(sizes, axis=1), np.hypot(sizes[:, 0], sizes[:, 1]))
  half = np.where(is_box[:, None], sizes, np.stack([sizes[:, 0], sizes[:, 0], sizes[:, 1]], axis=1))
  return radius, np.concatenate([np.zeros_like(half), half], axis=1)


class Stage:
  """A scene model and data to load scenes into; `model` and `data` stay the same objects."""

  def __init__(self, room: RoomConfig = RoomConfig()):
    self.room = room
    blank = scene.SceneParams(room=room, platform=scene.Pose2D(room.size[0] / 2, room.size[1] / 2, 0.0),
                              start=scene.Pose2D(0.3, 0.3, 0.0), obstacles=())
    self.model = scene.build_spec(blank, slots=room.max_obstacles).compile()
    # Loading moves geoms without rebuilding the collision tree; the drone flies by ray casts.
    self.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    self.data = mujoco.MjData(self.model)
    geoms = scene.scene_geoms(blank, slots=room.max_obstacles)
    self._ids = np.array([self.model.geom(g.name).id for g in geoms])
    self._rgba_ids = np.array([self.model.geom(g.name).id for g in geoms if not g.material])
    self._types = self.model.geom_type[self._ids]
    self._tello = self.model.body("tello").id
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
    m.geom_rgba[self._rgba_ids] = [g.rgba for g in geoms if not g.material]
    # The compiler flags geoms whose frame matches their body's, and kinematics then skips their
    # own quaternion; loaded geoms may turn, so they always use it (same result when they don't).
    m.geom_sameframe[self._ids] = mujoco.mjtSameFrame.mjSAMEFRAME_NONE
    m.body_pos[self._tello] = scene.start_position(params)
    m.body_quat[self._tello] = geometry.yaw_quat(params.start.yaw)
    mujoco.mj_resetData(m, self.data)  # mocap poses start from body_pos and body_quat
    mujoco.mj_forward(m, self.data)
    self.params = params
