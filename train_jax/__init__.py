"""Pure-JAX learning for tello-mj (no flax, no optax): the thesis CNN (`model`), a hand-written Adam
(`adam`), the training loop (`train`), metrics, checkpoints, and a trained model as a flight policy
(`policy`). It reads datasets through `tello_mj.pipeline.dataset`; tello-mj itself reaches this
package from its command line, and for `config.TrainConfig` (no learning library), which a
DAgger config holds."""

from train_jax import xla_flags as _xla_flags

_xla_flags.set_defaults()
