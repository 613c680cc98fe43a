"""A trained model as a policy: (image, sensors, previous commands) -> command index."""

import json
import pathlib

import jax
import jax.numpy as jnp
import numpy as np

from train_jax import checkpoint, model


@jax.jit
def _act(params, images, sensors, prev_commands):
  return jnp.argmax(model.apply(params, images, sensors, prev_commands), axis=1)


class Policy:
  """Loads runs/NAME (model.npz + model.json). Calls are jitted; the first one compiles.

  Args:
    directory: the run directory.
    camera: when given, the camera preset the caller renders with; a model trained on another one
      is refused (its images would look different).
  """

  def __init__(self, directory: pathlib.Path, camera: str | None = None):
    self.params, self.card = checkpoint.load_model(directory)
    arch = self.card.get("architecture", {})
    expected = model.Architecture(height=arch.get("height", 0), width=arch.get("width", 0))
    if arch != json.loads(json.dumps(expected.to_dict())):  # as model.json stores it
      raise checkpoint.CheckpointError(f"{directory}: architecture {arch} is not the thesis network "
                                       "this tello-mj runs; train it again")
    shapes = jax.tree_util.tree_map(lambda a: a.shape, self.params)
    want = jax.tree_util.tree_map(lambda a: a.shape, model.init(jax.random.PRNGKey(0), expected))
    if shapes != want:
      raise checkpoint.CheckpointError(f"{directory}: model.npz does not match model.json's architecture")
    trained_on = self.card.get("camera", {}).get("preset")
    if camera is not None and trained_on != camera:
      raise checkpoint.CheckpointError(f"{directory} was trained on the {trained_on!r} camera, not "
                                       f"{camera!r}; use that camera or another model")
    self.image_shape = (expected.height, expected.width)

  def batch(self, images, sensors, prev_commands) -> np.ndarray:
    """(B,) int commands for (B, H, W) uint8 images, (B, 3) sensors, (B, 2) previous commands."""
    images = np.asarray(images)
    if images.shape[1:] != self.image_shape:
      raise ValueError(f"images must be {self.image_shape}, got {images.shape[1:]}")
    return np.asarray(_act(self.params, images, np.asarray(sensors, np.float32),
                           np.asarray(prev_commands, np.int32)))

  def __call__(self, image, sensors, prev_commands) -> int:
    return int(self.batch(np.asarray(image)[None], np.asarray(sensors)[None],
                          np.asarray(prev_commands)[None])[0])
