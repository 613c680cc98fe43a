"""`tello-mj gen-scene` end to end, and its one-line errors."""

import json
import os
import subprocess
import sys

import cv2
import mujoco
import numpy as np
import pytest

from tello_mj import cli
from tello_mj.sim import scene

FILES = ("scene.xml", "scene.json", "top.png", "view.png")


def test_gen_scene_writes_the_four_files(tmp_path, capsys):
  assert cli.main(["gen-scene", "--seed", "4", "--obstacles", "3", "--out", str(tmp_path)]) == 0
  for name in FILES:
    assert (tmp_path / name).stat().st_size > 0
  assert capsys.readouterr().out.split() == [str(tmp_path / n) for n in FILES]
  params = scene.load_scene(tmp_path / "scene.json")
  assert len(params.obstacles) == 3
  model = mujoco.MjModel.from_xml_path(str(tmp_path / "scene.xml"))
  assert model.geom("obstacle_2").id >= 0
  top = cv2.imread(str(tmp_path / "top.png"))
  view = cv2.imread(str(tmp_path / "view.png"), cv2.IMREAD_GRAYSCALE)
  assert view.shape == (120, 160) and view.std() > 10
  # The map shows the platform in green and the drone in blue.
  b, g, r = (top[..., k].astype(int) for k in range(3))
  assert ((g - r > 60) & (g - b > 60)).sum() > 1000
  assert ((b - r > 100)).sum() > 20


def test_gen_scene_is_deterministic(tmp_path):
  for name in ("a", "b", "c"):
    seed = "9" if name != "c" else "10"
    assert cli.main(["gen-scene", "--seed", seed, "--camera", "diagonal", "--out", str(tmp_path / name)]) == 0
  read = lambda d: (json.loads((d / "scene.json").read_text()), cv2.imread(str(d / "view.png")))  # noqa: E731
  (ja, va), (jb, vb), (jc, vc) = read(tmp_path / "a"), read(tmp_path / "b"), read(tmp_path / "c")
  assert ja == jb and ja != jc
  np.testing.assert_array_equal(va, vb)
  assert not np.array_equal(va, vc)


@pytest.mark.parametrize("args, message", [
    (["--seed", "-1"], "must be in 0..9,223,372,036,854,775,807"),
    (["--seed", "x"], "expected an integer"),
    (["--seed", "1", "--obstacles", "11"], "0..10"),
    (["--seed", "1", "--camera", "wide"], "invalid choice"),
    ([], "required"),
])
def test_bad_arguments_give_one_line_and_exit_2(tmp_path, capsys, args, message):
  assert cli.main(["gen-scene", *args, "--out", str(tmp_path / "x")]) == 2
  err = capsys.readouterr().err
  assert err.count("\n") == 1 and message in err and "Traceback" not in err


def test_unwritable_out_gives_one_line_and_exit_2(tmp_path, capsys):
  blocker = tmp_path / "file"
  blocker.write_text("")
  assert cli.main(["gen-scene", "--seed", "1", "--out", str(blocker / "sub")]) == 2
  err = capsys.readouterr().err
  assert err.count("\n") == 1 and "cannot write to --out" in err


def test_no_gl_backend_names_the_packages(tmp_path):
  # glx needs an X display; without one no context can be made, like a machine without GL.
  env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
  env["MUJOCO_GL"] = "glx"
  result = subprocess.run([sys.executable, "-m", "tello_mj.cli", "gen-scene", "--seed", "1", "--out",
                           str(tmp_path)], env=env, capture_output=True, text=True, timeout=300)
  assert result.returncode == 2
  assert result.stderr.count("\n") == 1 and "libegl1" in result.stderr and "libosmesa6" in result.stderr
  assert not (tmp_path / "scene.xml").exists()


def test_a_progress_note_shows_on_a_terminal_only_and_the_next_line_replaces_it():
  import io

  from tello_mj.pipeline import progress

  class Terminal(io.StringIO):
    def isatty(self):
      return True

  term, log = Terminal(), io.StringIO()
  for stream in (term, log):
    bar = progress.Progress(10, "eval", unit="flights", stream=stream)
    bar.note("loading the policy")
    bar.update(10)
  assert term.getvalue().startswith("\reval 0/10 flights  loading the policy\033[K\reval 10/10 flights")
  assert log.getvalue().startswith("eval 10/10 flights") and "loading" not in log.getvalue()
  assert progress.clear(term) == "\r\033[K" and progress.clear(log) == ""
