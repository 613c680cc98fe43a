"""The ray executor (tello_mj.pipeline.cluster) on a local Ray instance of 2 CPUs: the same files
and reports as local workers, and a worker killed mid-run costs nothing but its flight's time."""

import collections
import functools
import os
import subprocess
import sys

import h5py
import numpy as np
import pytest

ray = pytest.importorskip("ray", reason="the ray extra: pip install '.[ray]' (make test installs it)")

import test_evaluate  # noqa: E402  (its ClumsyOracle: flights with mixed outcomes)

from tello_mj.pipeline import cluster, collect, evaluate, parallel, report  # noqa: E402
from tello_mj.sim.config import RoomConfig  # noqa: E402

RAY = parallel.Executor("ray")
for _module in (sys.modules[__name__], test_evaluate):  # actors cannot import tests/
  ray.cloudpickle.register_pickle_by_value(_module)


@pytest.fixture(scope="module", autouse=True)
def local_ray():
  cluster.connect(num_cpus=2)
  yield
  ray.shutdown()


def _columns(path):
  with h5py.File(path, "r") as f:
    return {k: f[k][:] for k in ("images", "sensors", "prev_commands", "labels", "optimal", "flight", "flights")}


def test_collect_on_ray_writes_the_local_file_and_resumes_the_same(tmp_path):
  config = collect.CollectConfig(samples=240, seed=4)
  collect.run(config, tmp_path / "local.h5", workers=2)
  small = collect.CollectConfig(samples=90, seed=4)  # a run cut short, then grown on Ray
  collect.run(small, tmp_path / "ray.h5", workers=2, executor=RAY)
  summary = collect.run(config, tmp_path / "ray.h5", workers=2, executor=RAY)
  assert summary["samples"] == 240 and summary["resumed_from"] > 0
  local, remote = _columns(tmp_path / "local.h5"), _columns(tmp_path / "ray.h5")
  assert len(local["labels"]) == 240
  for key in local:
    np.testing.assert_array_equal(remote[key], local[key], err_msg=key)


def test_eval_on_ray_gives_the_local_report(tmp_path):
  config = evaluate.EvalConfig(flights=12, seed=3)
  local = evaluate.run(config, test_evaluate.ClumsyOracle(), workers=2)
  remote = evaluate.run(config, test_evaluate.ClumsyOracle(), workers=2, executor=RAY)
  for name, records in (("local", local), ("ray", remote)):
    report.write(records, {"policy": "clumsy"}, tmp_path / name, RoomConfig())
  for name in ("report.json", "flights.csv", "flights.json", "report.md"):
    assert (tmp_path / "ray" / name).read_bytes() == (tmp_path / "local" / name).read_bytes(), name
  assert len(collections.Counter(r["outcome"] for r in local)) >= 2  # mixed outcomes: a real check


class DiesOnce:
  """A job that kills its own process the first time it reaches flight `at` (a marker file
  remembers), as a node lost mid-flight would; otherwise the wrapped job."""

  def __init__(self, make, at: int, marker: str):
    self.make, self.at, self.marker = make, at, marker

  def __enter__(self):
    self.context = self.make()
    job = self.context.__enter__()

    def run(index):
      if index == self.at and not os.path.exists(self.marker):
        open(self.marker, "w").close()
        os._exit(1)
      return job(index)
    return run

  def __exit__(self, *exc):
    return self.context.__exit__(*exc)


def test_a_worker_killed_mid_run_loses_only_its_flight_which_is_redone(tmp_path):
  config = collect.CollectConfig(samples=10_000, seed=2)
  make = functools.partial(collect.Collector, config)
  local = list(parallel.ordered(make, 0, 10, workers=2))
  marker = tmp_path / "died"
  dying = functools.partial(DiesOnce, make, 5, str(marker))
  remote = list(parallel.ordered(dying, 0, 10, workers=2, executor=RAY))
  assert marker.exists()  # a worker did die, at flight 5
  assert [f.record["index"] for f in remote] == list(range(10))  # no flight missing or twice
  assert sum(len(f.labels) for f in remote) == sum(len(f.labels) for f in local)
  for a, b in zip(remote, local):
    np.testing.assert_array_equal(a.images, b.images)
    np.testing.assert_array_equal(a.labels, b.labels)


class Fails:
  def __enter__(self):
    return lambda index: 1 / (index - 3)

  def __exit__(self, *exc):
    pass


def test_a_failing_job_stops_the_run_with_its_traceback():
  with pytest.raises(RuntimeError, match="(?s)test worker 1 failed.*ZeroDivisionError"):
    list(parallel.ordered(Fails, 0, 6, workers=2, name="test worker", executor=RAY))


def test_executor_checks_its_arguments():
  with pytest.raises(ValueError, match="executor must be one of local, ray"):
    parallel.Executor("slurm")
  with pytest.raises(ValueError, match="needs the ray executor"):
    parallel.Executor("local", "ray://head:10001")


def test_without_ray_the_cli_says_how_to_install_it(tmp_path):
  code = ("import sys; sys.modules['ray'] = None\n"  # as if Ray were not installed
          "from tello_mj.cli import main\n"
          f"sys.exit(main(['collect', '--samples', '50', '--out', {str(tmp_path / 'd.h5')!r}, '--executor', 'ray']))")
  done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
  assert done.returncode == 2
  assert done.stderr.strip().splitlines()[-1] == ("error: the ray executor needs Ray: pip install 'tello-mj[ray]'")
  assert not (tmp_path / "d.h5").exists()


def test_dagger_flights_on_ray_are_the_local_ones():
  """A round's flights: the learner (here the shipped model, with the oracle taking over some
  commands) flown by Ray actors, labelled by the oracle, as local workers fly them."""
  from tello_mj.models import SHIPPED_MODEL
  from tello_mj.pipeline import dagger
  from train_jax.policy import ModelPolicy
  config = dagger.DaggerConfig(rounds=2, samples_per_round=100)
  policy = ModelPolicy(SHIPPED_MODEL)

  def flights(executor):
    made = dagger._round_flights(config, 1, policy, None, 2, executor)
    try:
      return [next(made) for _ in range(4)]
    finally:
      made.close()
  local, remote = flights(parallel.LOCAL), flights(RAY)
  for a, b in zip(remote, local):
    assert a.record == b.record
    for key in ("images", "sensors", "prev_commands", "labels", "optimal"):
      np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)


def test_the_eval_command_on_ray_writes_the_local_report(tmp_path):
  from tello_mj import cli
  command = ["eval", "--policy", "oracle", "--flights", "6", "--seed", "2", "--workers", "2", "--out"]
  assert cli.main([*command, str(tmp_path / "local")]) == 0
  done = subprocess.run([sys.executable, "-m", "tello_mj.cli", *command, str(tmp_path / "ray"), "--executor", "ray"],
                        capture_output=True, text=True, timeout=300)  # (its own Ray: not this module's instance)
  assert done.returncode == 0, done.stderr
  assert "(2 workers on Ray)" in done.stdout
  assert (tmp_path / "ray" / "report.json").read_bytes() == (tmp_path / "local" / "report.json").read_bytes()
