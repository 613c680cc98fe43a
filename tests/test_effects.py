"""Camera effects (tello_mj.sim.effects): shape and dtype kept, zero strength is the identity, and
each effect does what it says on measurable statistics."""

import numpy as np
import pytest

from tello_mj.sim import effects
from tello_mj.sim.effects import CameraEffects


def _image(shape=(120, 160)):
  """A test card: a horizontal ramp with a bright square (edges for blur and blocks to act on)."""
  image = np.tile(np.linspace(40, 200, shape[1]).astype(np.uint8), (shape[0], 1))
  image[40:80, 60:100] = 250
  return image if len(shape) == 2 else np.repeat(image[..., None], shape[2], axis=2)


@pytest.mark.parametrize("shape", [(120, 160), (120, 160, 3)])
@pytest.mark.parametrize("fx", [CameraEffects(exposure=1.3), CameraEffects(gamma=0.8), CameraEffects(blur=1.0),
                                CameraEffects(noise=5.0), CameraEffects(jpeg_quality=30),
                                CameraEffects(0.8, 1.2, 0.7, 4.0, 50)])
def test_effects_keep_shape_and_dtype_and_change_the_image(shape, fx):
  image = _image(shape)
  out = effects.apply(image, fx, np.random.default_rng(0))
  assert out.shape == image.shape and out.dtype == np.uint8
  assert np.abs(out.astype(int) - image).mean() > 0.3


def test_zero_strength_is_the_identity_and_draws_nothing():
  image = _image()
  rng = np.random.default_rng(0)
  for fx in (CameraEffects(), CameraEffects(noise=0.0, blur=0.0, jpeg_quality=0)):
    out = effects.apply(image, fx, rng)
    np.testing.assert_array_equal(out, image)
  assert rng.random() == np.random.default_rng(0).random()  # the generator was not used


def test_each_effect_moves_the_statistic_it_should():
  image, rng = _image(), np.random.default_rng(1)
  brighter = effects.apply(image, CameraEffects(exposure=1.2), rng)
  assert brighter.mean() > image.mean() * 1.1
  lifted = effects.apply(image, CameraEffects(gamma=2.0), rng)  # gamma > 1 lifts the mid-tones
  assert lifted[:, 10].mean() > image[:, 10].mean() + 20
  blurred = effects.apply(image, CameraEffects(blur=2.0), rng)
  edge = lambda im: np.abs(np.diff(im.astype(int), axis=0)).max()  # noqa: E731 (the square's top edge)
  assert edge(blurred) < 0.6 * edge(image)
  noisy = effects.apply(image, CameraEffects(noise=6.0), rng)
  assert (noisy.astype(int) - image)[:, 20:50].std() == pytest.approx(6.0, rel=0.1)
  coarse = effects.apply(image, CameraEffects(jpeg_quality=10), rng)
  fine = effects.apply(image, CameraEffects(jpeg_quality=95), rng)
  assert np.abs(coarse.astype(int) - image).mean() > 2 * np.abs(fine.astype(int) - image).mean()


def test_the_same_generator_state_gives_the_same_noise():
  image = _image()
  fx = CameraEffects(noise=4.0, jpeg_quality=60)
  a = effects.apply(image, fx, np.random.default_rng(7))
  b = effects.apply(image, fx, np.random.default_rng(7))
  c = effects.apply(image, fx, np.random.default_rng(8))
  np.testing.assert_array_equal(a, b)
  assert np.any(a != c)


@pytest.mark.parametrize("bad", [dict(exposure=0.0), dict(gamma=-1.0), dict(blur=-0.1), dict(noise=-1.0),
                                 dict(jpeg_quality=101)])
def test_bad_strengths_are_refused(bad):
  with pytest.raises(ValueError):
    CameraEffects(**bad)
  with pytest.raises(ValueError, match="uint8"):
    effects.apply(np.zeros((4, 4), np.float32), CameraEffects(noise=1.0), np.random.default_rng(0))


def test_noise_from_a_field_is_a_window_of_it_with_the_asked_strength():
  image, rng = _image(), np.random.default_rng(2)
  field = effects.noise_field((240, 320), np.random.default_rng(3), 6.0)
  assert field.shape == (2, 240, 320) and field.dtype == np.uint8
  a = effects.apply(image, CameraEffects(noise=6.0), np.random.default_rng(2), field)
  b = effects.apply(image, CameraEffects(noise=6.0), np.random.default_rng(2), field)
  np.testing.assert_array_equal(a, b)
  assert (a.astype(int) - image)[:, 20:50].std() == pytest.approx(6.0, rel=0.1)
  c = effects.apply(image, CameraEffects(noise=6.0), rng, field)
  d = effects.apply(image, CameraEffects(noise=6.0), rng, field)  # the next frame: another window
  assert np.any(c != d)
  # A window of the field added with saturation: what rounding, adding and clipping each pixel gives.
  same = np.random.default_rng(2)
  y, x = (int(same.integers(0, n - m + 1)) for n, m in zip(field.shape[1:], image.shape))
  window = field[:, y:y + image.shape[0], x:x + image.shape[1]].astype(int)
  assert not np.any(window[0] * window[1])  # each pixel's noise is one part or the other
  noise = window[0] - window[1]
  np.testing.assert_array_equal(a, np.clip(image.astype(int) + noise, 0, 255))
  assert np.any(image.astype(int) + noise > 255)  # clipped (the test card's bright square)
  assert noise.std() == pytest.approx(6.0, rel=0.05)
  with pytest.raises(ValueError, match="noise field"):
    effects.apply(image, CameraEffects(noise=6.0), rng, field.astype(np.float32))
