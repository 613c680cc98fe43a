"""Flights flown side by side in one process, the policy asked once a step for all of them.

A learned policy's call costs more than its arithmetic (dispatch, and a batch of one frame leaves
cores and vector units idle), so a worker flies `n` flights in lockstep, each on its own rig, and
calls the policy once per step with every flight's observation (what that gains on a 2-core
machine: docs/benchmarks.md, "Flights in lockstep"). A flight that ends leaves its slot
to the next index; a recurrent pilot's state is kept per slot and reset where a flight starts.

A flight is a generator (`flight.steps`, or one that wraps it) that yields an Observation before
each command and is sent the command: `begin(index, seconds, slot)` makes flight `index` on the
rig of `slot`. Results come out in index order, whatever order the flights end in, and each is
what the flight gives when flown alone: a row of the policy's batch depends on that row's inputs
only (docs/decisions.md).

A policy batches when it has `batched(n)`, which returns an object with `start(slot)` (a flight
begins in the slot) and a call `(observations) -> commands`, observations a list of n entries
(None where a slot is empty). Other policies fly one flight at a time.
"""

import collections
import time
from collections.abc import Callable, Iterator

from tello_mj.pipeline import flight


def batches(policy) -> bool:
  """Whether `policy` can fly flights in lockstep."""
  return callable(getattr(policy, "batched", None))


def one_at_a_time(begin: Callable, indices: Iterator[int], policy) -> Iterator:
  """The results of flights `indices` flown one after another on slot 0's rig."""
  for index in indices:
    yield flight.fly_alone(lambda seconds, index=index: begin(index, seconds, 0), policy)


def run(begin: Callable, indices: Iterator[int], policy, n: int) -> Iterator:
  """The results of flights `indices`, in their order, flown `n` at a time (slots 0..n-1).

  Args:
    begin: begin(index, seconds, slot) -> the flight's generator (see the module docstring); its
      policy time is added to `seconds["policy"]` (this call's share of each batched call).
    indices: the flights, taken one by one as slots come free (an endless iterator is fine).
    policy: a policy that batches (`batches`); others fly `one_at_a_time`.
  """
  if n == 1 or not batches(policy):
    yield from one_at_a_time(begin, indices, policy)
    return
  batch = policy.batched(n)
  slots = [None] * n  # (index, generator, observation, seconds) of the flight in each slot
  order, done = collections.deque(), {}  # indices begun, in order; results of those that ended
  indices = iter(indices)

  def fill(slot: int) -> None:
    """Begins the next flight in `slot` (one that ends before its first command is done at once)."""
    slots[slot] = None
    for index in indices:
      order.append(index)
      seconds = {}
      steps = begin(index, seconds, slot)
      batch.start(slot)
      try:
        slots[slot] = (index, steps, next(steps), seconds)
        return
      except StopIteration as stop:
        done[index] = stop.value

  for slot in range(n):
    fill(slot)
  while True:
    while order and order[0] in done:
      yield done.pop(order.popleft())
    live = [s for s in range(n) if slots[s] is not None]
    if not live:
      return
    t0 = time.perf_counter()
    commands = batch([None if s is None else s[2] for s in slots])
    share = (time.perf_counter() - t0) / len(live)
    for slot in live:
      index, steps, _, seconds = slots[slot]
      seconds["policy"] = seconds.get("policy", 0.0) + share
      try:
        slots[slot] = (index, steps, steps.send(commands[slot]), seconds)
      except StopIteration as stop:
        done[index] = stop.value
        fill(slot)
