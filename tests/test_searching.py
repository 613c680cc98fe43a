"""The searching oracle: labels from what the flight's camera has shown (tello_mj.pipeline.searching)."""

import dataclasses
import math

import numpy as np
import pytest

from tello_mj import actions
from tello_mj.pipeline import evaluate, flight, searching
from tello_mj.sim import geometry, scene
from tello_mj.sim.appearance import Appearance
from tello_mj.sim.config import CameraConfig

HIDDEN = (11, 19)  # test rooms (seed 0) whose platform no heading shows from the start (search study)
VIEW = searching._view(CameraConfig(), Appearance())


@pytest.fixture(scope="module")
def evaluator():
  with evaluate.Evaluator(evaluate.EvalConfig(flights=100), searching.SearchingOracle()) as ev:
    yield ev


def _fly(ev, params, max_commands=100):
  """Flies the searching oracle in `params` from its start: (log, whether it had seen the platform
  before each command)."""
  ev.load(params)
  seen = []
  policy = ev.policy

  class Watch(flight.Policy):
    def reset(self):
      policy.reset()

    def __call__(self, obs):
      action = policy(obs)
      seen.append(policy.seen)
      return action

  return flight.fly(ev, params, Watch(), max_commands, keep_images=False), seen


def test_in_view_spans_the_fisheye_width_of_headings():
  lens = np.zeros(3)
  ahead, behind = np.array([2.0, 0.0, 0.0]), np.array([-2.0, 0.0, 0.0])
  shown = searching.in_view(np.stack([ahead, behind]), lens, 0.0, VIEW)
  # 150 deg diagonal, 4:3: +-71.6 deg across, so 15 of the 36 headings (0, +-10, ..., +-70 deg) see a point.
  assert shown[0].sum() == 15 and shown[1].sum() == 15
  assert shown[0, 0] and shown[0, 7] and shown[0, 29] and not shown[0, 8]
  assert shown[1, 18] and not shown[1, 0]
  below = searching.in_view(np.array([[0.1, 0.0, -2.0]]), lens, 0.0, VIEW)  # 87 deg below the horizon
  assert not below.any()  # the view reaches 65.9 + 10 deg down


def test_candidates_lie_in_the_room_clear_of_obstacles_and_start():
  params = scene.sample_scene(evaluate.EvalConfig(flights=1).room, np.random.default_rng(3), n_obstacles=8)
  c = searching.candidates(params)
  half, size = params.room.platform_size / 2, params.room.size
  assert 0 < len(c) < 19 * 19
  assert np.all(c >= half - 1e-9) and np.all(c[:, 0] <= size[0] - half + 1e-9)
  taken = [scene._obstacle_footprint(o) for o in params.obstacles] + [scene._start_footprint(params.room, params.start)]
  kept = {(round(x, 9), round(y, 9)) for x, y in c}
  for x in np.arange(half, size[0] - half + 1e-9, searching.CANDIDATE_STEP):  # every point of the grid: kept if clear
    for y in np.arange(half, size[1] - half + 1e-9, searching.CANDIDATE_STEP):
      square = geometry.footprint((x, y), (half, half), 0.0)
      clear = not any(geometry.polygons_overlap(square, fp) for fp in taken)
      assert clear == ((round(x, 9), round(y, 9)) in kept)
  empty = dataclasses.replace(params, obstacles=())
  assert len(searching.candidates(empty)) > len(c)


def test_a_platform_the_geometry_shows_is_in_the_rendered_image(evaluator):
  shown = rendered = agree = total = 0
  for index in range(8):
    params, path, _ = evaluator.draw_scene(index)
    truth = np.array([[params.platform.x, params.platform.y]])
    for a in path[:-1]:
      evaluator.drone.execute(a)
      geometric = bool(searching.shows(evaluator.drone, params, truth, VIEW)[0, 0])
      pixels = evaluator.platform_pixels()
      shown += geometric
      rendered += geometric and pixels > 0
      agree += geometric == (pixels > 0)
      total += 1
  assert total > 100 and shown > 50
  assert rendered >= 0.97 * shown  # (measured on 40 rooms: 571 of 573)
  assert agree >= 0.9 * total  # (measured: 97.3%; the render also counts slivers of a few pixels)


def test_commands_do_not_depend_on_where_an_unseen_platform_lies(evaluator):
  params, _, _ = evaluator.draw_scene(HIDDEN[0])
  log, seen = _fly(evaluator, params)
  blind = seen.index(True)  # commands flown before the platform showed
  assert blind >= 5
  evaluator.load(params)
  policy = searching.SearchingOracle()
  flight.fly(evaluator, params, policy, blind, keep_images=False)
  assert not policy.seen
  far = max(policy.open_candidates(), key=lambda c: math.hypot(c[0] - params.platform.x, c[1] - params.platform.y))
  moved = dataclasses.replace(params, platform=scene.Pose2D(float(far[0]), float(far[1]), params.platform.yaw))
  other, other_seen = _fly(evaluator, moved, blind)
  assert not any(other_seen)
  assert list(other.actions) == list(log.actions[:blind])
  # ...and they do once it shows: the two flights part after it.
  assert list(_fly(evaluator, moved)[0].actions) != list(log.actions)


@pytest.mark.parametrize("index", HIDDEN)
def test_it_finds_and_lands_on_a_platform_no_heading_shows_from_the_start(evaluator, index):
  params, path, _ = evaluator.draw_scene(index)
  log, seen = _fly(evaluator, params)
  assert log.ended == "landed" and flight.outcome(evaluator.drone, params, 0.1) == "landed_on_platform"
  assert not seen[0] and seen[-1] and not evaluator.policy.exhausted
  assert len(path) <= len(log) <= 100
  again, _ = _fly(evaluator, params)  # reset() starts afresh: the same flight twice
  assert list(again.actions) == list(log.actions)


def test_labels_are_sets_holding_their_command(evaluator):
  params, _, _ = evaluator.draw_scene(HIDDEN[1])
  evaluator.load(params)
  policy = searching.SearchingOracle()
  masks = []

  class Label(flight.Policy):
    def reset(self):
      policy.reset()

    def __call__(self, obs):
      action, mask = policy.label(obs)
      masks.append((action, mask))
      return action

  log = flight.fly(evaluator, params, Label(), 100, keep_images=False)
  assert masks[0] == (actions.TAKEOFF, 1 << actions.TAKEOFF)
  assert all(mask & (1 << a) and 0 < mask < 32 for a, mask in masks)
  assert log.ended == "landed"


def test_an_unsupported_camera_is_refused():
  with pytest.raises(ValueError, match="single pinhole"):
    searching._view(CameraConfig(preset="half"), Appearance())


def test_a_forward_flown_by_someone_else_ends_the_look_round(evaluator):
  params, _, _ = evaluator.draw_scene(2)  # a turn shows the platform: the oracle looks round first
  evaluator.load(params)
  policy = searching.SearchingOracle()
  flown = []

  class Learner(flight.Policy):  # as in DAgger: the oracle labels every state, a learner flies
    def reset(self):
      policy.reset()

    def __call__(self, obs):
      label = policy.label(obs)[0]
      flown.append(label)
      return actions.FORWARD if obs.step == 1 else label

  log = flight.fly(evaluator, params, Learner(), 3, keep_images=False)
  assert log.ended == "limit" and len(flown) == 3
  assert flown[0] == actions.TAKEOFF and flown[1] == actions.CCW  # a look round it did not fly
  assert policy._belief.moved and policy._belief.looked == 1  # then no more of it
