"""Collection: label shares like the thesis, determinism across workers, durability under SIGKILL."""

import os
import pathlib
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from tello_mj import cli
from tello_mj.pipeline import collect, dataset
from tello_mj.sim.config import RoomConfig


def _shares(labels):
  return np.bincount(labels, minlength=5) / len(labels)


def test_sophisticated_label_shares_in_empty_rooms_match_the_thesis(tmp_path):
  config = collect.CollectConfig(samples=2000, room=RoomConfig(max_obstacles=0))
  collect.run(config, tmp_path / "d.h5")
  with dataset.Dataset(tmp_path / "d.h5") as data:
    takeoff, land, forward, cw, ccw = _shares(data.labels())
    assert data.n_samples == 2000
    flights = data.flights
  # The thesis's shares are 5, 5, 40, 50% turns: one takeoff and one land in ~20 commands. Shorter
  # paths than the thesis's search turn less: ~44% forwards, ~45% turns (measured on 150 rooms).
  assert abs(takeoff - 0.05) < 0.015 and abs(land - 0.05) < 0.015
  assert abs(forward - 0.44) < 0.04 and abs(cw + ccw - 0.45) < 0.04
  # One takeoff and one land per whole flight; every flight's length is its optimal path's.
  assert (flights["n_samples"][:-1] == flights["bfs_length"][:-1]).all()
  assert takeoff * 2000 == pytest.approx(len(flights), abs=1)


def test_naive_samples_are_dominated_by_rotations(tmp_path):
  collect.run(collect.CollectConfig(samples=80, method="naive"), tmp_path / "n.h5")
  with dataset.Dataset(tmp_path / "n.h5") as data:
    shares = _shares(data.labels())
    assert len(data.flights) == 80 and (data.flights["n_samples"] == 1).all()
  assert shares[3] + shares[4] > 0.5 and shares[3] + shares[4] > 2 * shares[2]
  assert shares[0] == 0  # naive poses are in the air


def _columns(path):
  with h5py.File(path, "r") as f:
    return {k: f[k][:] for k in ("images", "sensors", "prev_commands", "labels", "flight", "flights")}


def test_same_seed_same_bytes_and_worker_count_does_not_matter(tmp_path):
  config = collect.CollectConfig(samples=300, seed=5)
  for name, workers in (("a", 2), ("b", 2), ("c", 1)):
    collect.run(config, tmp_path / f"{name}.h5", workers=workers)
  a, b, c = (_columns(tmp_path / f"{n}.h5") for n in "abc")
  assert a["images"].tobytes() == b["images"].tobytes()

  for key in a:
    np.testing.assert_array_equal(a[key], c[key], err_msg=key)
  other = tmp_path / "d.h5"
  collect.run(collect.CollectConfig(samples=300, seed=6), other, workers=2)
  assert not np.array_equal(_columns(other)["flights"]["obstacle_volume"], a["flights"]["obstacle_volume"])


def _children(pid: int) -> list[int]:
  out = []
  for stat in pathlib.Path("/proc").glob("[0-9]*/stat"):
    try:
      fields = stat.read_text().rsplit(")", 1)[1].split()
    except OSError:
      continue
    if int(fields[1]) == pid:
      out.append(int(stat.parent.name))
  return out


def _alive(pid: int) -> bool:
  """Running (a zombie waiting for its reaper counts as gone)."""
  try:
    return pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
  except OSError:
    return False


def _collect_cmd(path, samples=900):
  return [sys.executable, "-m", "tello_mj.cli", "collect", "--samples", str(samples), "--out",
          str(path), "--workers", "2", "--seed", "3"]


def test_sigkill_leaves_whole_flights_and_the_same_command_resumes(tmp_path):
  path = tmp_path / "k.h5"
  proc = subprocess.Popen(_collect_cmd(path), stderr=subprocess.PIPE, text=True)
  line = proc.stderr.readline()  # the first progress line: about 10% written
  assert "collect" in line, line
  time.sleep(0.3)
  children = _children(proc.pid)
  # Python's resource tracker leaves on its own when its pipe closes: under load, seconds later.
  tracker = [pid for pid in children if b"resource_tracker" in pathlib.Path(f"/proc/{pid}/cmdline").read_bytes()]
  workers = [pid for pid in children if pid not in tracker]
  assert len(workers) >= 2 and len(tracker) <= 1  # the two collection workers
  os.kill(proc.pid, signal.SIGKILL)
  proc.wait()
  for pids, seconds in ((workers, 1.0), (tracker, 30.0)):  # workers with their parent, not later
    deadline = time.monotonic() + seconds
    while any(_alive(pid) for pid in pids) and time.monotonic() < deadline:
      time.sleep(0.02)
    assert not any(_alive(pid) for pid in pids), pids
  with dataset.Dataset(path) as data:
    flights, n = data.flights, data.n_samples
    assert 0 < n < 900
    assert (flights["index"] == np.arange(len(flights))).all()
    assert (flights["n_samples"] == flights["bfs_length"]).all()  # whole flights only
    assert flights["n_samples"].sum() == n
  done = subprocess.run(_collect_cmd(path), capture_output=True, text=True, timeout=600)
  assert done.returncode == 0, done.stderr
  assert "resuming" in done.stderr
  fresh = tmp_path / "fresh.h5"
  collect.run(collect.CollectConfig(samples=900, seed=3), fresh, workers=2)
  resumed, uninterrupted = _columns(path), _columns(fresh)
  assert len(resumed["labels"]) == 900
  for key in resumed:
    np.testing.assert_array_equal(resumed[key], uninterrupted[key], err_msg=key)


@pytest.mark.parametrize("damage", ["version", "truncate"])
def test_bad_files_give_one_line_and_stay_untouched(tmp_path, capsys, damage):
  path = tmp_path / "x.h5"
  collect.run(collect.CollectConfig(samples=60), path)
  if damage == "version":
    with h5py.File(path, "r+") as f:
      f.attrs["schema_version"] = 99
  else:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
  before = path.read_bytes()
  assert cli.main(["collect", "--samples", "60", "--out", str(path)]) == 2
  err = capsys.readouterr().err
  assert err.count("\n") == 1
  assert ("schema version 99" in err) if damage == "version" else ("truncated" in err)
  assert path.read_bytes() == before


def test_collect_cli_prints_the_histogram_and_saves_it(tmp_path, capsys):
  path = tmp_path / "c.h5"
  assert cli.main(["collect", "--samples", "120", "--out", str(path), "--camera", "half"]) == 0
  out = capsys.readouterr().out
  assert "collected 120 samples" in out and "forward" in out
  assert (tmp_path / "c.labels.png").stat().st_size > 1000
  assert dataset.inspect(path)["config"]["camera"]["preset"] == "half"
  assert cli.main(["collect", "--samples", "120", "--out", str(path), "--seed", "4"]) == 2
  assert "other settings" in capsys.readouterr().err


def test_collected_optimal_sets_hold_the_label_and_its_ties(tmp_path):
  config = collect.CollectConfig(samples=400, seed=5)
  collect.run(config, tmp_path / "d.h5")
  with dataset.Dataset(tmp_path / "d.h5") as data:
    rows = data.read(np.arange(data.n_samples))
  labels, masks = rows["labels"].astype(int), rows["optimal"].astype(int)
  assert np.all((masks >> labels) & 1)  # the search's own command is always optimal
  sizes = np.array([bin(m).count("1") for m in masks])
  # Ties: ~10% of samples over exact poses (29% on the thesis's 14 cm lattice); never 4 or more.
  assert 0.05 < np.mean(sizes > 1) < 0.3 and sizes.max() <= 3
  assert np.all(masks[labels == 0] == 1) and np.all(masks[labels == 1] == 2)  # takeoff, land alone
  single = collect.CollectConfig(samples=100, seed=5, optimal_sets=False)
  collect.run(single, tmp_path / "s.h5")
  with dataset.Dataset(tmp_path / "s.h5") as data:
    rows = data.read(np.arange(data.n_samples))
  np.testing.assert_array_equal(rows["optimal"], 1 << rows["labels"].astype(int))


def test_the_cli_writes_the_same_file_byte_for_byte_for_any_worker_count(tmp_path):
  env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
  for workers in (1, 2):
    subprocess.run([sys.executable, "-m", "tello_mj.cli", "collect", "--samples", "150", "--seed", "8",
                    "--workers", str(workers), "--out", str(tmp_path / f"{workers}.h5")],
                   check=True, capture_output=True, env=env, timeout=300)
  assert (tmp_path / "1.h5").read_bytes() == (tmp_path / "2.h5").read_bytes()


def test_a_larger_samples_grows_the_file_to_what_one_run_would_write(tmp_path, capsys):
  path = tmp_path / "g.h5"
  assert cli.main(["collect", "--samples", "70", "--seed", "2", "--out", str(path)]) == 0
  with dataset.Dataset(path) as data:
    last = data.flights[-1]
    assert last["n_samples"] < last["bfs_length"]  # the budget cut the last flight short
  capsys.readouterr()
  assert cli.main(["collect", "--samples", "160", "--seed", "2", "--out", str(path)]) == 0
  assert "growing" in capsys.readouterr().err
  collect.run(collect.CollectConfig(samples=160, seed=2), tmp_path / "once.h5")
  grown, once = _columns(path), _columns(tmp_path / "once.h5")
  for key in grown:
    np.testing.assert_array_equal(grown[key], once[key], err_msg=key)
  assert dataset.inspect(path)["config"]["samples"] == 160
  assert cli.main(["collect", "--samples", "160", "--seed", "3", "--out", str(path)]) == 2
  assert "other settings" in capsys.readouterr().err
