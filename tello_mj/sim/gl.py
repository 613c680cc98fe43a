"""Choice of MuJoCo's off-screen GL backend. Imports no MuJoCo at the top: the command line's
choice (`choose_backend`) must precede MuJoCo's import; a library user's is made at the first
camera (`context_class`), whatever was imported before."""

import importlib
import os
import subprocess
import sys

BACKENDS = ("egl", "osmesa")
GL_HELP = ("no OpenGL backend works for MuJoCo off-screen rendering; install EGL or OSMesa, "
           "e.g. 'apt-get install libegl1 libgl1-mesa-dri libosmesa6', or set MUJOCO_GL to a backend "
           "that works here (egl, osmesa, glx or glfw with a display)")
# A context alone is not proof (GLFW "makes" one without a display): also make MuJoCo's own.
_PROBE = ("import mujoco; c = mujoco.GLContext(8, 8); c.make_current(); "
          "r = mujoco.MjrContext(mujoco.MjModel.from_xml_string('<mujoco/>'), 100); r.free(); c.free()")


class GLUnavailable(RuntimeError):
  """No backend could make an OpenGL context."""


def _works(backend: str) -> bool:
  env = {**os.environ, "MUJOCO_GL": backend}
  try:
    result = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, timeout=120)
  except (OSError, subprocess.TimeoutExpired):
    return False
  return result.returncode == 0


def choose_backend() -> str:
  """Sets MUJOCO_GL to the first backend that makes a context (a user's own MUJOCO_GL is tried alone).

  Each try runs in a child process, because MuJoCo reads MUJOCO_GL once, at import. When MuJoCo is
  already imported (a library user, the tests) the variable can no longer change and is returned.
  Raises GLUnavailable naming the Debian packages to install.
  """
  # Mesa's llvmpipe: rasterize in the rendering thread. Its helper threads only add migrations on
  # a busy 2-core machine (measured in bench/: ~690 frames/s with one helper, ~950 with none).
  os.environ.setdefault("LP_NUM_THREADS", "0")
  if "mujoco" in sys.modules:
    return os.environ.get("MUJOCO_GL", "")
  requested = os.environ.get("MUJOCO_GL", "").strip().lower()
  for backend in (requested,) if requested else BACKENDS:
    if _works(backend):
      os.environ["MUJOCO_GL"] = backend
      return backend
  tried = requested or " and ".join(BACKENDS)
  raise GLUnavailable(f"{GL_HELP} (tried MUJOCO_GL={tried})")


_chosen = None  # the GLContext class this process renders with, once the first camera asked


def context_class():
  """The GLContext class to render with. MuJoCo picks one at import from MUJOCO_GL, GLFW when it is
  unset, which needs a display (without one its context cannot hold MuJoCo's, and trying it leaves
  the process unable to use another). So where MUJOCO_GL is unset and there is no display, the first
  of BACKENDS that works here (probed in a child process, 0.2-0.4 s, once a process) is used, and
  MUJOCO_GL set for the processes this one starts. Raises GLUnavailable when none works."""
  global _chosen
  if _chosen is None:
    import mujoco
    display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    if os.environ.get("MUJOCO_GL") or display:
      _chosen = mujoco.GLContext
    else:
      os.environ.setdefault("LP_NUM_THREADS", "0")  # (as choose_backend: before Mesa starts)
      for backend in BACKENDS:
        if _works(backend):
          _chosen = importlib.import_module(f"mujoco.{backend}").GLContext
          os.environ["MUJOCO_GL"] = backend
          break
      else:
        raise GLUnavailable(f"{GL_HELP} (MUJOCO_GL is unset and there is no display; tried {' and '.join(BACKENDS)})")
  return _chosen
