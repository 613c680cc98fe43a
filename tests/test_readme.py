"""The Python examples of the README and docs/python-api.md run as a user would paste them, and print
what their comments say."""

import os
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent


def _blocks(page: str = "docs/python-api.md") -> list[str]:
  return re.findall(r"```python\n(.*?)```", (ROOT / page).read_text(), re.S)


def _run(code: str, tmp_path: pathlib.Path) -> str:
  script = tmp_path / "example.py"
  script.write_text(code)
  env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")}  # as pasted
  result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env,
                          cwd=tmp_path, timeout=300)
  assert result.returncode == 0, result.stderr
  return result.stdout


def test_the_drone_example_crashes_where_its_comment_says(tmp_path):
  code = _blocks()[0]
  assert "# True: the way was clear" in code and "# False: it hit the wall" in code
  checked = code.replace("ok = drone.forward(50)                 # True", "assert drone.forward(50)  # True", 1)
  checked = checked.replace("ok = drone.forward(50)                 # False",
                            "assert not drone.forward(50) and drone.crashed  # False", 1)
  assert checked.count("assert ") == 2
  out = _run(checked + "print(image.shape, image.dtype, image.std() > 5)\n", tmp_path)
  sensors, picture = out.strip().splitlines()
  assert sensors == "[1.        1.1241764 4.       ]"
  assert picture == "(120, 160) uint8 True"


def test_the_policy_example_prints_its_outcomes(tmp_path):
  out = _run(_blocks()[1], tmp_path)
  assert out.strip() == str({"landed_on_platform": 0.0, "crashed": 0.0, "landed_outside": 0.0,
                             "did_not_land": 1.0, "unreachable": 0.0})


def test_the_gymnasium_example_lands(tmp_path):
  block = _blocks("README.md")[0]
  assert "gymnasium.make" in block
  assert _run(block, tmp_path).strip() == "landed_on_platform 1.0"
