"""MuJoCo reads MUJOCO_GL at import, so it is set here, before any test imports it."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("TELLO_MJ_COMPILE_CACHE", "off")  # training's compiled code stays out of ~/.cache
