"""Indexed jobs over worker processes, merged back in index order.

Job i goes to worker i % W, so what each index produces never depends on the number of workers;
the consumer receives results start, start + 1, ... exactly as one process would make them.
Workers are spawned (not forked: MuJoCo's GL contexts and JAX do not survive a fork), pinned to
one core each (docs/decisions.md), and leave on their own when the consumer dies. The same jobs
can run on Ray actors instead (`Executor("ray")`, tello_mj.pipeline.cluster), with the same order.
"""

import ctypes
import dataclasses
import multiprocessing as mp
import os
import queue as queue_lib
import signal
import sys
import traceback
from collections.abc import Callable, Iterator

from tello_mj.pipeline import progress

PR_SET_PDEATHSIG = 1  # prctl(2)
EXECUTORS = ("local", "ray")


@dataclasses.dataclass(frozen=True)
class Executor:
  """Where the workers run: "local" processes of this machine, or "ray" actors of a Ray cluster
  at `address` (None: the RAY_ADDRESS variable, else a Ray instance started on this machine)."""
  kind: str = "local"
  address: str | None = None

  def __post_init__(self):
    if self.kind not in EXECUTORS:
      raise ValueError(f"executor must be one of {', '.join(EXECUTORS)}, got {self.kind!r}")
    if self.kind == "local" and self.address is not None:
      raise ValueError("a Ray address needs the ray executor")


LOCAL = Executor()


def _first_index(start: int, worker: int, workers: int) -> int:
  """The first index >= start that belongs to `worker`."""
  return start + (worker - start) % workers


def _indices(start: int, stop: int | None, step: int = 1) -> Iterator[int]:
  index = start
  while stop is None or index < stop:
    yield index
    index += step


def _die_with(parent: int) -> None:
  """Asks the kernel to kill this process the moment its parent dies (Linux), and leaves now if
  the parent is already gone; elsewhere the queue loop below notices within a second."""
  if sys.platform.startswith("linux"):
    try:
      ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
      pass
  if os.getppid() != parent:
    os._exit(0)


def _results(job, indices: Iterator[int]) -> Iterator:
  """job(i) for each index, in order: through `job.imap(indices)` where the job has one (one that
  works on several indices at once, tello_mj.pipeline.lockstep)."""
  return job.imap(indices) if hasattr(job, "imap") else map(job, indices)


def _worker(make: Callable, worker: int, workers: int, start: int, stop: int | None, queue,
            parent: int) -> None:
  _die_with(parent)
  signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole group: the consumer decides
  try:
    if hasattr(os, "sched_setaffinity"):  # one core each (docs/decisions.md: llvmpipe migrations)
      os.sched_setaffinity(0, {worker % os.cpu_count()})
    with make() as job:
      first = _first_index(start, worker, workers)
      for index, result in zip(_indices(first, stop, workers), _results(job, _indices(first, stop, workers))):
        item = (index, result)
        while True:  # wait for room in the queue, but not past the parent's death
          try:
            queue.put(item, timeout=1.0)
            break
          except queue_lib.Full:
            if os.getppid() != parent:  # orphaned: leave at once, without waiting to flush
              queue.cancel_join_thread()  # items nobody will read
              os._exit(0)
  except Exception:  # reported to the parent, which raises it
    queue.put((-1, traceback.format_exc()))


def ordered(make: Callable, start: int = 0, stop: int | None = None, workers: int = 1,
            name: str = "worker", executor: Executor = LOCAL, ahead: int = 2) -> Iterator:
  """Yields job(start), job(start + 1), ... up to `stop` (forever when None), in order.

  Args:
    make: a picklable callable returning a context manager whose `__enter__` gives `job`, a
      callable index -> picklable result that depends on the index only. Each worker makes its own.
      A job with `imap(indices)` (results in the order of the indices) is given its worker's
      indices through it; Ray actors call the job index by index.
    workers: processes; 1 runs the jobs in this process (with the local executor).
    name: what the jobs are, for error messages.
    executor: local processes, or Ray actors (each job's result is the same either way).
    ahead: results each local worker may have ready before the consumer takes them. The consumer
      takes them in turn, so a worker whose next job is long holds the others up once they are
      this far ahead: more evens out jobs of uneven length, at the cost of that many results in
      memory (and flown in vain where the consumer stops early).
  Close the generator (or leave a `for` loop) to stop the workers.
  """
  if workers < 1:
    raise ValueError(f"workers must be >= 1, got {workers}")
  if executor.kind == "ray":
    from tello_mj.pipeline import cluster
    yield from cluster.ordered(make, start, stop, workers, name, executor.address)
    return
  if workers == 1:
    with make() as job:
      yield from _results(job, _indices(start, stop))
    return
  ctx = mp.get_context("spawn")
  queues = [ctx.Queue(maxsize=ahead) for _ in range(workers)]
  procs = [ctx.Process(target=_worker, args=(make, w, workers, start, stop, queues[w], os.getpid()),
                       daemon=True) for w in range(workers)]
  for p in procs:
    p.start()
  try:
    for index in _indices(start, stop):
      w = index % workers
      while True:
        try:
          got, result = queues[w].get(timeout=1.0)
          break
        except queue_lib.Empty:
          progress.check_interrupt()  # (a SIGINT the command line recorded)
          if not procs[w].is_alive():
            raise RuntimeError(f"{name} {w} died (exit code {procs[w].exitcode})") from None
      if got == -1:
        raise RuntimeError(f"{name} {w} failed:\n{result}")
      assert got == index, (got, index)
      yield result
  finally:
    for p in procs:
      p.terminate()
    for p in procs:
      p.join()
