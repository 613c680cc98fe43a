"""Renders the Tello model for its model card: mjcf/tello/tello.png (visual geoms, three-quarter view).

    MUJOCO_GL=egl python -m research.render_mjcf
"""

import pathlib

import cv2
import mujoco
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCENE = """<mujoco>
  <visual><global offwidth="640" offheight="400"/><headlight ambient="0.45 0.45 0.45" diffuse="0.5 0.5 0.5"/></visual>
  <asset><texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.74 0.76 0.78"
      width="256" height="256"/><material name="grid" texture="grid" texrepeat="8 8"/></asset>
  <worldbody><light pos="0.3 -0.3 0.6" dir="-0.4 0.4 -1"/>
    <geom type="plane" size="0.4 0.4 0.01" pos="0 0 -0.0205" material="grid"/></worldbody>
</mujoco>"""


def main() -> None:
  spec = mujoco.MjSpec.from_string(SCENE)
  tello = mujoco.MjSpec.from_file(str(ROOT / "mjcf" / "tello" / "tello.xml"))
  spec.worldbody.add_frame().attach_body(tello.body("tello"), "t_", "")
  model = spec.compile()
  data = mujoco.MjData(model)
  mujoco.mj_forward(model, data)
  camera = mujoco.MjvCamera()
  camera.lookat[:] = (0.0, 0.0, 0.0)
  camera.distance, camera.azimuth, camera.elevation = 0.22, 215.0, -28.0
  option = mujoco.MjvOption()
  option.geomgroup[:] = (1, 1, 1, 0, 0, 0)  # visual geoms, not the collision box
  with mujoco.Renderer(model, 400, 640) as renderer:
    renderer.update_scene(data, camera, option)
    image = renderer.render()
  out = ROOT / "mjcf" / "tello" / "tello.png"
  cv2.imwrite(str(out), cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR))
  print(out)


if __name__ == "__main__":
  main()
