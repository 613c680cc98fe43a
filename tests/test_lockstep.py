"""Flights in lockstep (tello_mj.pipeline.lockstep): each flight as it is flown alone, for any
batch and worker count; a batched model's rows as the model gives them one flight at a time."""

import itertools

import jax
import numpy as np
import pytest

from tello_mj.models import SHIPPED_MODEL
from tello_mj.pipeline import dagger, evaluate, lockstep, report
from train_jax import checkpoint, model
from train_jax.policy import ModelPolicy, Policy


class _Counting:
  """A policy with a memory: a flight's command is (its first observation + commands so far) % 5;
  batched, it keeps that memory per slot and counts its calls and starts."""

  def __init__(self):
    self.starts, self.calls = [], []

  def reset(self):
    self.first, self.steps = None, 0

  def __call__(self, obs):
    self.first = obs if self.first is None else self.first
    self.steps += 1
    return (self.first + self.steps) % 5

  def batched(self, n):
    slots = [_Counting() for _ in range(n)]
    outer = self

    class Batch:
      def start(self, slot):
        outer.starts.append(slot)
        slots[slot].reset()

      def __call__(self, observations):
        outer.calls.append(sum(o is not None for o in observations))
        return [None if obs is None else slots[k](obs) for k, obs in enumerate(observations)]
    return Batch()


def _flight(index, seconds, slot):
  """Flight `index`: 0-6 commands (index % 7), each observation index * 10 + step; returns what it was sent."""
  got = []
  for step in range(index % 7):
    got.append((yield index * 10 + step))
  return index, got


def test_the_runner_gives_each_flight_its_own_result_in_index_order_from_an_endless_stream():
  alone = list(lockstep.one_at_a_time(_flight, range(30), _Counting()))
  for n in (2, 3, 8):
    policy = _Counting()
    got = list(itertools.islice(lockstep.run(_flight, itertools.count(), policy, n), 30))
    assert got == alone, n
    assert max(policy.calls) == n and len(policy.starts) >= 30  # full batches; a start per flight begun
  assert alone[3] == (3, [1, 2, 3]) and alone[7] == (7, [])  # 7: no command at all, ends before the first


def _history_model(directory):
  directory.mkdir()
  arch = model.Architecture(n_prev=4, frames=2)
  params = model.init(jax.random.PRNGKey(1), arch)
  checkpoint.save_model(directory, params, {"kind": "history", "architecture": arch.to_dict(),
                                            "camera": {"preset": "fisheye"}})
  return directory


@pytest.mark.parametrize("kind", ["recurrent", "history"])
def test_a_model_flying_flights_side_by_side_gives_each_the_logits_it_gets_alone(tmp_path, kind):
  policy = Policy(SHIPPED_MODEL if kind == "recurrent" else _history_model(tmp_path / "h"))
  rng = np.random.default_rng(0)
  lengths = [5, 2, 3, 4]  # flights 0, 1 in slots 0, 1; 2 starts in slot 1 at step 2, 3 in slot 1 at step 5
  flights = [(rng.integers(0, 256, (n, *policy.image_shape), dtype=np.uint8), rng.normal(0, 1, (n, 3)),
              rng.integers(-1, 5, (n, 2))) for n in lengths]
  alone = []
  for images, sensors, prev in flights:
    policy.reset()
    alone.append(np.concatenate([policy.logits(images[t:t + 1], sensors[t:t + 1], prev[t:t + 1])
                                 for t in range(len(images))]))
  policy.reset()
  slot1 = [(1, 0), (1, 1), (2, 0), (2, 1), (2, 2), (3, 0), (3, 1), (3, 2), (3, 3)]  # (flight, step) per step
  for t, (f, s) in enumerate(slot1):
    rows = [(0, min(t, 4)), (f, s)]  # slot 0 flies flight 0, then keeps its last frame (an empty slot)
    logits = policy.logits(np.stack([flights[g][0][u] for g, u in rows]), np.stack([flights[g][1][u] for g, u in rows]),
                           np.stack([flights[g][2][u] for g, u in rows]), starts=np.array([t == 0, s == 0]))
    np.testing.assert_allclose(logits[1], alone[f][s], atol=1e-5)
    if t < 5:
      np.testing.assert_allclose(logits[0], alone[0][t], atol=1e-5)
  assert np.abs(alone[3][3] - alone[3][0]).max() > 1e-3  # the memory moves the logits


def _outcomes(records):
  return [{k: v for k, v in r.items() if k != "seconds"} for r in records]


def test_eval_and_dagger_fly_the_same_flights_for_any_batch_and_worker_count():
  policy = ModelPolicy(SHIPPED_MODEL)
  config = evaluate.EvalConfig(flights=48, camera=policy.camera)
  one = evaluate.run(config, policy)
  for workers, batch in ((1, 8), (2, 5)):
    records = evaluate.run(config, policy, workers=workers, batch_flights=batch)
    assert _outcomes(records) == _outcomes(one), (workers, batch)
    assert report.summarize(records, {}) == report.summarize(one, {})
    assert all(r["seconds"]["policy"] > 0 for r in records)
  assert len({r["flight_length"] for r in one}) > 10  # flights end at many steps: slots refill out of turn
  config = dagger.DaggerConfig(rounds=2, samples_per_round=100, camera=policy.camera)
  with dagger.DaggerFlyer(config, 1, policy) as flyer:
    alone = [flyer.flight(k) for k in range(6)]
  with dagger.DaggerFlyer(config, 1, policy, batch_flights=4) as flyer:
    side_by_side = list(flyer.imap(range(6)))
  for a, b in zip(alone, side_by_side, strict=True):
    assert a.record == b.record and a.labels.tolist() == b.labels.tolist()
    np.testing.assert_array_equal(a.images, b.images)
    np.testing.assert_array_equal(a.poses, b.poses)
