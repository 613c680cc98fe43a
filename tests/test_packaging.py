"""The wheel carries what the package reads at run time: the MJCF assets and the shipped model."""

import json
import os
import pathlib
import shutil
import subprocess
import sys
import zipfile

ROOT = pathlib.Path(__file__).resolve().parent.parent


def test_a_wheel_installed_elsewhere_generates_a_scene_from_another_directory(tmp_path):
  source = tmp_path / "source"  # a copy, so that the build leaves nothing in the checkout
  shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(
      ".git", ".venv", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache", "demo", "runs", "reports"))
  subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                  "-w", str(tmp_path / "wheel"), str(source)], check=True, capture_output=True)
  (wheel,) = (tmp_path / "wheel").glob("tello_mj-*.whl")
  names = zipfile.ZipFile(wheel).namelist()
  for name in ("tello_mj/mjcf/tello/tello.xml", "tello_mj/mjcf/platform/assets/marker.png",
               "tello_mj/mjcf/tello/README.md", "tello_mj/models/tello-fisheye/model.npz",
               "tello_mj/models/tello-fisheye-thesis/model.npz", "tello_mj/models/tello-fisheye-random/model.npz",
               "tello_mj/cli/__main__.py", "train_jax/policy.py"):
    assert name in names, name
  subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target",
                  str(tmp_path / "site"), str(wheel)], check=True, capture_output=True)
  elsewhere = tmp_path / "elsewhere"
  elsewhere.mkdir()
  env = {**os.environ, "PYTHONPATH": str(tmp_path / "site"), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
  found = subprocess.run([sys.executable, "-c", "from tello_mj.sim import scene; print(scene.MJCF_DIR)"],
                         cwd=elsewhere, env=env, capture_output=True, text=True, check=True)
  assert pathlib.Path(found.stdout.strip()) == tmp_path / "site" / "tello_mj" / "mjcf"
  subprocess.run([sys.executable, "-m", "tello_mj.cli", "gen-scene", "--seed", "3", "--out", "room"],
                 cwd=elsewhere, env=env, capture_output=True, check=True)
  assert json.loads((elsewhere / "room" / "scene.json").read_text())["version"] >= 1
  assert (elsewhere / "room" / "view.png").stat().st_size > 1000
