"""The Tello model card facts and the platform marker hold in the shipped files."""

import cv2
import mujoco
import numpy as np

from tello_mj.sim import scene
from tello_mj.sim.marker import draw_marker


def test_tello_dimensions_mass_and_groups():
  model = mujoco.MjModel.from_xml_path(str(scene.TELLO_XML))
  box = model.geom("tello_box")
  np.testing.assert_allclose(2 * box.size, [0.098, 0.0925, 0.041])
  np.testing.assert_allclose(box.size, scene.TELLO_HALF)
  assert abs(model.body_subtreemass[model.body("tello").id] - 0.080) < 1e-9
  groups = model.geom_group
  collision = np.flatnonzero(groups == 3)
  assert collision.tolist() == [box.id]
  visual = np.flatnonzero(groups == 2)
  assert len(visual) == model.ngeom - 1
  assert (model.geom_contype[visual] == 0).all() and (model.geom_conaffinity[visual] == 0).all()


def test_tello_link_tree_and_camera():
  model = mujoco.MjModel.from_xml_path(str(scene.TELLO_XML))
  names = {model.body(i).name: model.body(model.body_parentid[i]).name for i in range(1, model.nbody)}
  assert names["camera"] == names["sensor"] == names["arm_fl_br"] == names["arm_fr_bl"] == "tello"
  for arm, motors in (("arm_fl_br", ("fl", "br")), ("arm_fr_bl", ("fr", "bl"))):
    for m in motors:
      assert names[f"motor_{m}"] == arm and names[f"rotor_{m}"] == f"motor_{m}"
  fpv = model.camera("fpv")
  assert model.body(model.cam_bodyid[fpv.id]).name == "camera"
  assert model.body("camera").pos[0] > 0  # at the front


def test_every_visual_geom_fits_the_envelope():
  model = mujoco.MjModel.from_xml_path(str(scene.TELLO_XML))
  data = mujoco.MjData(model)
  mujoco.mj_kinematics(model, data)
  half = np.array(scene.TELLO_HALF)
  box, cylinder, sphere = (int(mujoco.mjtGeom.mjGEOM_BOX), int(mujoco.mjtGeom.mjGEOM_CYLINDER),
                           int(mujoco.mjtGeom.mjGEOM_SPHERE))
  angles = np.linspace(0, 2 * np.pi, 720, endpoint=False)
  ring = np.c_[np.cos(angles), np.sin(angles)]
  for g in np.flatnonzero(model.geom_group == 2):
    # The geom's outline in its own frame (box corners; a cylinder's two rims; a sphere's three
    # great circles), turned into the drone frame: the whole geom, not only its centre.
    size, kind = model.geom_size[g], model.geom_type[g]
    if kind == box:
      local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * size
    elif kind == cylinder:
      local = np.concatenate([np.c_[size[0] * ring, np.full(len(ring), z)] for z in (-size[1], size[1])])
    elif kind == sphere:
      local = size[0] * np.concatenate([np.c_[ring, np.zeros(len(ring))],
                                        np.c_[ring[:, :1], np.zeros(len(ring)), ring[:, 1:]],
                                        np.c_[np.zeros(len(ring)), ring]])
    else:
      raise AssertionError(f"no outline for geom type {kind} ({model.geom(g).name})")
    world = data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T
    assert (np.abs(world) <= half + 1e-6).all(), (model.geom(g).name, np.abs(world).max(axis=0))


def test_marker_png_is_the_procedural_marker():
  shipped = cv2.imread(str(scene.MARKER_PNG), cv2.IMREAD_GRAYSCALE)
  np.testing.assert_array_equal(shipped, draw_marker())
  assert set(np.unique(shipped)) == {0, 255}
  assert 0.2 < (shipped == 0).mean() < 0.8  # high contrast: both colours cover much of the pad
