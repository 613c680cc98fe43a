"""The input normalisation of the recurrent pilot (train_jax/contrast.py): what it takes out of a frame,
and that training, its model card and the policy all see frames through it."""

import jax
import numpy as np
import pytest
from conftest import config_file

from train_jax import contrast, recurrent


def _textured(seed: int = 0) -> np.ndarray:
  """A 120x160 frame of stripes and checks with a brightness ramp across it (a light from the left)."""
  rng = np.random.default_rng(seed)
  y, x = np.mgrid[0:120, 0:160]
  pattern = 0.5 + 0.25 * np.sin(x / 3.0) * np.cos(y / 5.0) + 0.05 * rng.standard_normal((120, 160))
  ramp = 0.6 + 0.4 * x / 160
  return np.clip(255 * pattern * ramp * 0.8, 0, 255).astype(np.uint8)


def test_the_norms_offered_are_none_and_each_filter():
  assert contrast.NORMS == ("none", *contrast.FILTERS)


def test_local_contrast_takes_out_gain_offset_and_slow_light_and_keeps_the_pattern():
  frame = _textured()
  y = contrast.local(frame)
  assert y.dtype == np.uint8 and y.shape == frame.shape
  assert abs(float(y.mean()) - 128) < 3 and 20 < float(y.std()) < 45  # centred, about SCALE per unit spread
  brighter = np.clip(0.6 * frame.astype(np.float32) + 60, 0, 255).astype(np.uint8)  # other exposure and black level
  assert np.abs(contrast.local(brighter).astype(int) - y).mean() < 4.0  # (EPS damps the dimmer frame a little)
  assert np.abs(brighter.astype(int) - frame).mean() > 20  # while the frames themselves differ
  flat = np.full((120, 160), 90, np.uint8)
  assert (contrast.local(flat) == 128).all()  # nothing to see in a flat wall
  assert np.corrcoef(y.ravel().astype(float), frame.ravel().astype(float))[0, 1] > 0.5  # the pattern stays
  stack = np.stack([frame, flat, brighter])[None]  # (B, T, H, W): frame by frame
  np.testing.assert_array_equal(contrast.local(stack)[0], [y, contrast.local(flat), contrast.local(brighter)])
  assert contrast.apply(frame, "none") is frame
  with pytest.raises(ValueError, match="input_norm must be one of none, local, lowpass"):
    recurrent.RecurrentArchitecture(input_norm="global")


def test_a_low_pass_hides_what_camera_blur_noise_and_blocks_change():
  import cv2

  from tello_mj.sim import effects
  frame = _textured()
  y = contrast.lowpass(frame)
  assert y.dtype == np.uint8 and y.shape == frame.shape
  assert abs(float(y.mean()) - float(frame.mean())) < 1.0  # the same grey levels on average
  assert float(y.std()) < float(frame.std())  # less detail
  flat = np.full((120, 160), 90, np.uint8)
  assert (contrast.lowpass(flat) == 90).all()
  # A Tello-like camera at the held-out looks' strongest: blur 1.2 px, noise 8, JPEG quality 20.
  camera = effects.CameraEffects(blur=1.2, noise=8.0, jpeg_quality=20)
  seen = effects.apply(frame, camera, np.random.default_rng(0))
  raw_change = np.abs(seen.astype(int) - frame).mean()
  low_change = np.abs(contrast.lowpass(seen).astype(int) - y).mean()
  assert raw_change > 5 and low_change < 0.5 * raw_change  # what the camera changes, the filter hides
  assert np.abs(cv2.GaussianBlur(y, (0, 0), 1.2).astype(int) - y).mean() < 0.6 * np.abs(
      cv2.GaussianBlur(frame, (0, 0), 1.2).astype(int) - frame).mean()  # one more blur changes it less
  stack = np.stack([frame, flat])[None, None]  # (1, 1, 2, H, W): frame by frame
  np.testing.assert_array_equal(contrast.apply(stack, "lowpass")[0, 0], [y, flat])
  with pytest.raises(ValueError, match="got 'global'"):
    contrast.apply(frame, "global")


def test_auto_exposure_brings_a_dim_room_to_mid_grey_and_keeps_its_shapes():
  frame = _textured()
  y = contrast.exposure(frame)
  assert y.dtype == np.uint8 and y.shape == frame.shape
  assert abs(float(y.mean()) - contrast.EXPOSURE_MEAN) < 1.0
  dim = (0.4 * frame.astype(np.float32)).astype(np.uint8)  # the same room under a weaker light
  assert abs(float(dim.mean()) - float(frame.mean())) > 30  # a camera without exposure control: darker
  assert np.abs(contrast.exposure(dim).astype(int) - y).mean() < 2.0  # through the filter: the same frame
  assert np.corrcoef(y.ravel().astype(float), frame.ravel().astype(float))[0, 1] > 0.99  # one gain: shapes stay
  black = np.zeros((120, 160), np.uint8)
  assert (contrast.exposure(black) == 0).all()  # nothing to amplify in a black frame
  bright = np.full((120, 160), 250, np.uint8)
  assert (contrast.exposure(bright) == 128).all()  # a flat frame comes out mid-grey
  stack = np.stack([frame, dim])[None]  # (B, T, H, W): frame by frame, each its own gain
  np.testing.assert_array_equal(contrast.apply(stack, "exposure")[0], [y, contrast.exposure(dim)])


def test_equalisation_spreads_a_dark_floor_and_keeps_the_order_of_grey_levels():
  frame = _textured()
  scene = frame.copy()
  scene[60:] = (0.3 * frame[60:]).astype(np.uint8)  # a dark floor under bright walls
  y = contrast.equalize(scene)
  assert y.dtype == np.uint8 and y.shape == scene.shape and y.min() == 0 and y.max() == 255
  floor_in, floor_out = scene[60:].astype(float), y[60:].astype(float)
  assert floor_out.std() > 2 * floor_in.std()  # the floor's levels pulled apart
  assert floor_out.std() > 2 * contrast.exposure(scene)[60:].astype(float).std()  # more than one gain does
  order = np.argsort(scene.ravel(), kind="stable")
  assert (np.diff(y.ravel()[order].astype(int)) >= 0).all()  # darker stays darker (or as dark)
  np.testing.assert_array_equal(contrast.equalize((scene // 2) + 40), contrast.equalize(scene // 2))  # an offset
  flat = np.full((120, 160), 90, np.uint8)
  assert (contrast.equalize(flat) == 90).all()  # one level: nothing to spread
  stack = np.stack([scene, frame])[None]
  np.testing.assert_array_equal(contrast.apply(stack, "equalize")[0], [y, contrast.equalize(frame)])


@pytest.mark.parametrize("norm", ["local", "lowpass", "exposure", "equalize"])
def test_a_normalising_pilot_trains_on_normalised_frames_and_flies_on_them(tmp_path, norm):
  from tello_mj.pipeline import dataset
  from train_jax import checkpoint, sequences, train
  from train_jax.policy import Policy
  path = tmp_path / "d.h5"
  rng = np.random.default_rng(1)
  with dataset.DatasetWriter(path, {"fake": True, "camera": {"preset": "fisheye"}}, (120, 160)) as w:
    for i in range(10):
      n = 4
      w.append_flight({"index": i, "bfs_length": n}, rng.integers(0, 256, (n, 120, 160), dtype=np.uint8),
                      np.zeros((n, 3), np.float32), np.full((n, 2), -1, np.int8), rng.integers(0, 5, n, dtype=np.int8))
  config = train.TrainConfig(epochs=1, patience=1, arch="recurrent", hidden=8, batch=4, input_norm=norm)
  train.fit(config, path, tmp_path / "m")
  params, card = checkpoint.load_model(tmp_path / "m")
  assert card["architecture"]["input_norm"] == norm and card["train"]["input_norm"] == norm
  with dataset.Dataset(path) as data:  # the card's test scores are the network's on normalised frames
    raw = sequences.FlightBatches.read(data, "test", 4)
    seen = sequences.FlightBatches.read(data, "test", 4, norm=norm)
  assert card["test"]["set_accuracy"] == pytest.approx(sequences.evaluate(params, seen)["set_accuracy"])
  np.testing.assert_array_equal(seen.flights[0]["images"], contrast.apply(raw.flights[0]["images"], norm))
  policy = Policy(tmp_path / "m", "fisheye")
  frame, sensors, prev = raw.flights[0]["images"][:1], np.zeros((1, 3), np.float32), np.full((1, 2), -1)
  got = policy.logits(frame, sensors, prev)
  h = recurrent.initial_state(params, 1)
  want, _ = recurrent.step(params, h, contrast.apply(frame, norm), sensors, prev)
  np.testing.assert_allclose(got, np.asarray(want), atol=1e-5)
  unfiltered, _ = recurrent.step(params, h, frame, sensors, prev)
  assert np.abs(np.asarray(unfiltered) - got).max() > 1e-4  # (the filter changes what it sees)
  plain = recurrent.RecurrentArchitecture(hidden=8)
  assert "input_norm" not in plain.to_dict()  # model.json files written before the option read the same
  with pytest.raises(ValueError, match="for arch 'thesis'"):
    train.TrainConfig(input_norm=norm)
  assert jax.tree_util.tree_structure(params) == jax.tree_util.tree_structure(recurrent.init(jax.random.PRNGKey(0),
                                                                                              plain))


def test_dagger_and_the_command_line_pass_the_option_on_and_refuse_it_for_other_networks(tmp_path, capsys):
  from tello_mj import cli
  from tello_mj.pipeline import dagger
  config = dagger.DaggerConfig(rounds=1, samples_per_round=10,
                               train=dagger.training(arch="recurrent", input_norm="local"))
  assert config.identity()["train"]["input_norm"] == "local"
  with pytest.raises(ValueError, match="for arch 'recurrent' only, not for arch 'thesis'"):
    dagger.training(input_norm="local")
  (tmp_path / "d.h5").touch()  # (train looks for its data first)
  dagger_command = ["dagger", "--rounds", "1", "--samples-per-round", "9"]
  for command, fields in ((["train", "--data", str(tmp_path / "d.h5")], {"input_norm": "local"}),
                          (dagger_command, {"train": {"input_norm": "local"}})):
    capsys.readouterr()
    assert cli.main([*command, "--out", str(tmp_path / "out"), "--config",
                     config_file(tmp_path / "c.json", **fields)]) == 2
    assert "arch 'recurrent'" in capsys.readouterr().err and not (tmp_path / "out").exists()
