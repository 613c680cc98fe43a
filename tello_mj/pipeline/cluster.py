"""Indexed jobs on Ray actors (`pip install 'tello-mj[ray]'`), merged back in index order.

The same contract as tello_mj.pipeline.parallel.ordered: each actor makes its own job (a rig,
a policy) once and keeps it for its life; job i goes to actor i % W; the consumer receives
results start, start + 1, ... as one process would make them. Results travel back to the driver
(the process that writes the dataset or the report), so a cluster run writes the same files, in
the same place, as a local one. An actor that dies (its node lost, its process killed) is started
again and its unfinished jobs are run again: a job's result depends on its index only, so a redone
flight is the same flight, and the consumer never sees one twice. docs/cluster.md.
"""

import logging
import os
import pickle
from collections.abc import Callable, Iterator

INSTALL = "pip install 'tello-mj[ray]'"
IN_FLIGHT = 2  # jobs queued per actor, as the local workers' queues hold
RESTARTS = 3  # times an actor (and its unfinished jobs) is started again before the run fails
LOCAL_CONFIG = {  # a Ray instance started here (docs/decisions.md); the user's own settings win
    "RAY_worker_niceness": "0",  # Ray's 15 starves the actors on a busy machine
    "RAY_max_direct_call_object_size": str(4 * 2**20),  # a flight (0.4-2 MB) inline, not via the object store
}
ENV = ("MUJOCO_GL", "PYOPENGL_PLATFORM", "LP_NUM_THREADS", "XLA_FLAGS")  # what actors inherit from the driver


class MissingRay(RuntimeError):
  """The ray executor was asked for and Ray is not installed."""


def require():
  """The ray module, or MissingRay saying how to install it."""
  try:
    import ray
  except ImportError:
    raise MissingRay(f"the ray executor needs Ray: {INSTALL}") from None
  return ray


def _on_this_machine(address: str | None) -> bool:
  """Whether `connect(address)` starts (or started) a Ray instance on this machine."""
  return address is None and not os.environ.get("RAY_ADDRESS")


def connect(address: str | None = None, num_cpus: int | None = None):
  """Joins the Ray cluster at `address` (None: RAY_ADDRESS, else a Ray instance started on this
  machine with `num_cpus` CPUs, all when None, without dashboard and with LOCAL_CONFIG) unless
  this process already has; returns the ray module."""
  ray = require()
  if not ray.is_initialized():
    local = _on_this_machine(address)
    if local:
      for key, value in LOCAL_CONFIG.items():
        os.environ.setdefault(key, value)
    ray.init(address=address, logging_level=logging.WARNING,
             **({"include_dashboard": False, "num_cpus": num_cpus} if local else {}))
  return ray


class _Holder:
  """One actor's job: made once, kept for the actor's life."""

  def __init__(self, make: Callable, core: int | None = None):
    if core is not None and hasattr(os, "sched_setaffinity"):  # as local workers (docs/decisions.md)
      os.sched_setaffinity(0, {core})
    self._context = make()
    self._job = self._context.__enter__()

  def run(self, index: int) -> bytes:
    # Pickled here and unpickled by the driver: arrays come back writable, as from local workers.
    return pickle.dumps(self._job(index), protocol=pickle.HIGHEST_PROTOCOL)


def actors(make: Callable, workers: int, address: str | None = None) -> list:
  """`workers` actors (one CPU each) holding `make()`'s job, restarted when they die. On a cluster
  they get the driver's GL and thread settings (ENV); a Ray instance on this machine has them
  already (its workers inherit this process's environment, which saves starting fresh worker
  processes), and there actor w is pinned to core w as local worker w is."""
  ray = connect(address)
  local = _on_this_machine(address)
  env = {} if local else {k: os.environ[k] for k in ENV if k in os.environ}
  cores = os.cpu_count() if local else None
  remote = ray.remote(num_cpus=1, max_restarts=RESTARTS, max_task_retries=RESTARTS)(_Holder)
  return [remote.options(runtime_env={"env_vars": env} if env else None).remote(make, w % cores if cores else None)
          for w in range(workers)]


def ordered(make: Callable, start: int = 0, stop: int | None = None, workers: int = 1,
            name: str = "worker", address: str | None = None) -> Iterator:
  """Yields job(start), job(start + 1), ... up to `stop` (forever when None), in order, from
  `workers` Ray actors. Close the generator (or leave a `for` loop) to stop them."""
  pool = actors(make, workers, address)  # (joins the cluster)
  ray = require()
  pending = {}  # index -> the result's reference
  submitted = start
  try:
    index = start
    while stop is None or index < stop:
      while submitted < index + IN_FLIGHT * workers and (stop is None or submitted < stop):
        pending[submitted] = pool[submitted % workers].run.remote(submitted)
        submitted += 1
      try:
        result = ray.get(pending.pop(index))
      except ray.exceptions.RayTaskError as error:
        raise RuntimeError(f"{name} {index % workers} failed:\n{error}") from None
      except ray.exceptions.RayActorError as error:
        raise RuntimeError(f"{name} {index % workers} died, also after {RESTARTS} restarts: {error}") from None
      yield pickle.loads(result)
      index += 1
  finally:
    for ref in pending.values():  # queued jobs nobody will read
      ray.cancel(ref)
    for actor in pool:
      ray.kill(actor)
