"""A full disk loses nothing silently: the dataset keeps its last whole flight, the command says so
in one line (exit 2), and the same command resumes, once there is space, to the uninterrupted file."""

import json
import os
import shutil
import subprocess
import sys

import h5py
import numpy as np
import pytest

from tello_mj import cli
from tello_mj.pipeline import collect, dataset

COLUMNS = ("images", "sensors", "prev_commands", "labels", "optimal", "flight")


def _assert_same_samples(path, reference):
  with h5py.File(path, "r") as a, h5py.File(reference, "r") as b:
    n = int(a.attrs["n_samples"])
    assert n == int(b.attrs["n_samples"])
    for key in COLUMNS:
      np.testing.assert_array_equal(a[key][:n], b[key][:n], err_msg=key)
    np.testing.assert_array_equal(a["flights"][: a.attrs["n_flights"]], b["flights"][: b.attrs["n_flights"]])


def _assert_prefix(path, reference):
  """`path` holds whole flights, each equal to the reference's."""
  with h5py.File(path, "r") as a, h5py.File(reference, "r") as b:
    n, flights = int(a.attrs["n_samples"]), int(a.attrs["n_flights"])
    assert flights > 0 and n == int(a["flights"][flights - 1]["first_sample"] + a["flights"][flights - 1]["n_samples"])
    for key in COLUMNS:
      np.testing.assert_array_equal(a[key][:n], b[key][:n], err_msg=key)
    return flights


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
  path = tmp_path_factory.mktemp("ref") / "ref.h5"
  collect.run(collect.CollectConfig(samples=600, optimal_sets=False), path)
  return path


class _FailingWrites:
  """Makes the `fail_at`-th write of image rows raise the error a full disk gives."""

  def __init__(self, monkeypatch, fail_at: int):
    self.calls, self.fail_at = 0, fail_at
    original = h5py.Dataset.__setitem__

    def setitem(ds, key, value):
      if ds.name == "/images":
        self.calls += 1
        if self.calls == self.fail_at:
          raise OSError(28, "Can't write data (file write failed: errno = 28, error message = "
                            "'No space left on device')")
      return original(ds, key, value)

    monkeypatch.setattr(h5py.Dataset, "__setitem__", setitem)


def test_an_injected_write_failure_keeps_whole_flights_and_resumes_to_the_same_file(
    tmp_path, monkeypatch, capsys, uninterrupted):
  path = tmp_path / "d.h5"
  failing = _FailingWrites(monkeypatch, fail_at=12)
  args = ["collect", "--samples", "600", "--single-labels", "--out", str(path)]
  assert cli.main(args) == 2
  err = [line for line in capsys.readouterr().err.splitlines() if not line.startswith("collect ")]
  assert len(err) == 1 and failing.calls == 12  # the progress lines aside, one line
  assert ("no space left on device while writing flight 11" in err[0]
          and "the file holds flights 0..10" in err[0] and "rerun the same command to resume" in err[0]), err
  assert _assert_prefix(path, uninterrupted) == 11
  monkeypatch.undo()  # space again
  assert cli.main(args) == 0
  _assert_same_samples(path, uninterrupted)


def test_a_writer_refuses_to_write_after_a_failed_write(tmp_path, monkeypatch):
  _FailingWrites(monkeypatch, fail_at=2)
  with dataset.DatasetWriter(tmp_path / "d.h5", {"x": 1}, (4, 4)) as writer:
    rows = (np.zeros((3, 4, 4), np.uint8), np.zeros((3, 3), np.float32), np.zeros((3, 2), np.int8),
            np.zeros(3, np.int8))
    writer.append_flight({"index": 0}, *rows)
    with pytest.raises(dataset.DatasetWriteError, match="holds flights 0..0 \\(3 samples\\)"):
      writer.append_flight({"index": 1}, *rows)
    with pytest.raises(dataset.DatasetWriteError, match="closed"):
      writer.append_flight({"index": 2}, *rows)
  assert dataset.inspect(tmp_path / "d.h5")["n_samples"] == 3


def _mount_tmpfs(where, size: str) -> str | None:
  """Mounts a small tmpfs at `where`; the reason when that cannot be done here."""
  if os.geteuid() != 0 or shutil.which("mount") is None:
    return "needs root and mount(8) to make a small filesystem"
  where.mkdir()
  result = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)],
                          capture_output=True, text=True)
  return None if result.returncode == 0 else f"cannot mount a tmpfs here ({result.stderr.strip()})"


def test_a_real_full_filesystem(tmp_path, uninterrupted):
  small = tmp_path / "small"
  reason = _mount_tmpfs(small, "2m")
  if reason:
    pytest.skip(reason)
  try:
    args = [sys.executable, "-m", "tello_mj.cli", "collect", "--samples", "600", "--single-labels",
            "--out", str(small / "d.h5")]
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    result = subprocess.run(args, capture_output=True, text=True, env=env, timeout=300)
    assert result.returncode == 2, result.stderr[-2000:]  # not 139: no segfault
    last = result.stderr.strip().splitlines()[-1]
    assert "no space left on device while writing flight" in last and "Traceback" not in result.stderr
    assert "Exception ignored" not in result.stderr
    shutil.copy(small / "d.h5", tmp_path / "d.h5")
  finally:
    subprocess.run(["umount", str(small)], check=False)
  flights = _assert_prefix(tmp_path / "d.h5", uninterrupted)
  assert f"holds flights 0..{flights - 1}" in last
  args[-1] = str(tmp_path / "d.h5")
  assert subprocess.run(args, capture_output=True, env=env, timeout=300).returncode == 0
  _assert_same_samples(tmp_path / "d.h5", uninterrupted)


class _FullAt:
  """Makes the `fail_at`-th whole-file write (tello_mj.pipeline.files) whose name ends with
  `suffix` fail as a full disk does, half-way through the temporary file."""

  def __init__(self, monkeypatch, suffix: str, fail_at: int = 1):
    from tello_mj.pipeline import files
    self.calls, self.fail_at = 0, fail_at
    original = files.os.replace

    def replace(src, dst):
      if str(dst).endswith(suffix):
        self.calls += 1
        if self.calls == self.fail_at:
          raise OSError(28, "No space left on device")
      return original(src, dst)

    monkeypatch.setattr(files.os, "replace", replace)


def test_training_on_a_full_disk_keeps_the_last_checkpoint_and_resumes(tmp_path, monkeypatch, capsys):
  from test_cli_flows import _noisy_data, _weights
  data = _noisy_data(tmp_path / "d.h5", n_flights=16)
  base = ["train", "--data", str(data), "--seed", "0", "--epochs", "2", "--patience", "2"]
  assert cli.main([*base, "--out", str(tmp_path / "whole")]) == 0
  failing = _FullAt(monkeypatch, "checkpoint.npz", fail_at=2)
  capsys.readouterr()
  assert cli.main([*base, "--out", str(tmp_path / "cut")]) == 2
  err = capsys.readouterr().err.strip().splitlines()[-1]
  assert failing.calls == 2 and "no space left on device while writing" in err and "--resume" in err
  assert not list((tmp_path / "cut").glob("*.tmp"))  # nothing half-written stays
  from train_jax import checkpoint
  _, meta = checkpoint.load_resume(tmp_path / "cut" / "checkpoint.npz")
  assert len(meta["history"]) == 1  # epoch 1's checkpoint, intact
  monkeypatch.undo()
  assert cli.main([*base, "--out", str(tmp_path / "cut"), "--resume"]) == 0
  whole, _ = _weights(tmp_path / "whole")
  resumed, _ = _weights(tmp_path / "cut")
  for name in whole:
    np.testing.assert_array_equal(whole[name], resumed[name], err_msg=name)


def test_an_eval_report_on_a_full_disk_is_one_line_and_leaves_no_half_file(tmp_path, monkeypatch, capsys):
  _FullAt(monkeypatch, "flights.json")
  out = tmp_path / "rep"
  assert cli.main(["eval", "--policy", "oracle", "--flights", "2", "--out", str(out)]) == 2
  err = capsys.readouterr().err.strip().splitlines()[-1]
  assert err.startswith("tello-mj: error: no space left on device while writing") and "flights.json" in err
  assert not (out / "flights.json").exists() and not list(out.glob("*.tmp"))


def test_a_write_into_a_missing_folder_says_so_and_does_not_ask_for_space(tmp_path):
  from tello_mj.pipeline import files
  try:
    files.write_json(tmp_path / "no" / "such" / "folder.json", {"a": 1})
  except OSError as e:
    assert str(e) == (f"No such file or directory while writing {tmp_path / 'no' / 'such' / 'folder.json'}; "
                      "check that its folder exists and can be written, then rerun")
  else:
    raise AssertionError("a write into a missing folder passed")
  assert not (tmp_path / "no").exists()


def test_a_write_never_goes_through_a_link_at_its_temporary_name(tmp_path):
  from tello_mj.pipeline import files
  target = tmp_path / "precious.txt"
  target.write_text("keep me")
  (tmp_path / "report.json.tmp").symlink_to(target)  # left there by someone, or a crash and a prank
  files.write_json(tmp_path / "report.json", {"a": 1})
  assert target.read_text() == "keep me" and json.loads((tmp_path / "report.json").read_text()) == {"a": 1}
  assert not (tmp_path / "report.json.tmp").exists() and not (tmp_path / "report.json").is_symlink()


@pytest.mark.parametrize("group", [False, True])
def test_ctrl_c_stops_collect_in_one_line_and_keeps_what_it_wrote(tmp_path, group):
  import signal
  out = tmp_path / "d.h5"
  env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
  proc = subprocess.Popen([sys.executable, "-m", "tello_mj.cli", "collect", "--samples", "20000", "--workers", "2",
                           "--out", str(out)], stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)
  first = proc.stderr.readline()  # the first 10% line: flights are being written
  assert first.startswith("collect"), first
  if group:  # a terminal's Ctrl-C: the whole process group, workers included
    os.killpg(proc.pid, signal.SIGINT)
  else:
    proc.send_signal(signal.SIGINT)
  try:
    err = proc.stderr.read()
    assert proc.wait(timeout=60) == 130, err
  finally:
    proc.kill()
  assert "Traceback" not in err and "Exception ignored" not in err
  assert err.strip().splitlines()[-1].startswith("tello-mj: interrupted")
  with dataset.Dataset(out) as data:
    assert data.n_samples > 0  # the flights it had written
