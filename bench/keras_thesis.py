"""The thesis network in Keras 3 on TensorFlow, as the thesis trained it, for bench/bench_keras.py.

Runs in the benchmark's own environment (tensorflow-cpu), never in tello-mj's: it imports only
TensorFlow, Keras and NumPy. Prints one JSON line: the training rate of `model.fit` at batch 32
(class-weighted cross-entropy, L2 0.005 on the kernels, Adam), after a warm-up epoch, and the time
of each block's forward and backward pass alone at batch 32.

    python bench/keras_thesis.py --steps 200
"""

import argparse
import json
import os
import time

os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")

import numpy as np  # noqa: E402
import tensorflow as tf  # noqa: E402
from tensorflow import keras  # noqa: E402

FILTERS, KERNELS = (8, 16, 8, 32), (3, 3, 5, 7)
L2 = 0.005
CLASS_WEIGHTS = (1.0, 1.0, 1.0, 1.0, 1.0)  # the weights do not change the arithmetic


def network() -> keras.Model:
  image = keras.Input((120, 160, 1))
  sensors = keras.Input((3,))
  previous = keras.Input((10,))  # two one-hot previous commands
  x = image
  for f, k in zip(FILTERS, KERNELS):
    x = keras.layers.Conv2D(f, k, activation="relu", kernel_regularizer=keras.regularizers.l2(L2))(x)
    x = keras.layers.MaxPooling2D(2)(x)
  x = keras.layers.Concatenate()([keras.layers.Flatten()(x), sensors, previous])
  for units in (32, 32):
    x = keras.layers.Dense(units, activation="relu", kernel_regularizer=keras.regularizers.l2(L2))(x)
  out = keras.layers.Dense(5, kernel_regularizer=keras.regularizers.l2(L2))(x)
  return keras.Model([image, sensors, previous], out)


class _Clock(keras.callbacks.Callback):
  """The time from the end of batch SKIP to the end of the epoch's last batch."""

  SKIP = 10

  def on_train_batch_end(self, batch, logs=None):
    if batch == self.SKIP:
      self.start = time.perf_counter()
    self.end, self.batches = time.perf_counter(), batch - self.SKIP


def fit_rate(steps: int, repeats: int) -> list[float]:
  """Samples/s of model.fit at batch 32, `repeats` epochs of `steps` batches after one warm-up
  epoch, timed from the 10th batch of each to its last (the epoch's set-up left out)."""
  rng = np.random.default_rng(0)
  n = 32 * steps
  x = [rng.random((n, 120, 160, 1), np.float32), rng.random((n, 3), np.float32),
       np.eye(10, dtype=np.float32)[rng.integers(0, 10, n)]]
  y = rng.integers(0, 5, n)
  model = network()
  assert model.count_params() == 34_061, model.count_params()
  model.compile(optimizer=keras.optimizers.Adam(1e-3),
                loss=keras.losses.SparseCategoricalCrossentropy(from_logits=True))
  weights = dict(enumerate(CLASS_WEIGHTS))
  model.fit(x, y, batch_size=32, epochs=1, class_weight=weights, verbose=0)  # compiles
  rates = []
  for _ in range(repeats):
    clock = _Clock()
    model.fit(x, y, batch_size=32, epochs=1, class_weight=weights, verbose=0, callbacks=[clock])
    rates.append(32 * clock.batches / (clock.end - clock.start))
  return rates


def block_times(repeats: int) -> list[float]:
  """ms of one conv + ReLU + pool block's forward and backward pass (weights, and the input but
  for the first block) at batch 32, each block alone, median of `repeats` x 50 calls."""
  shapes, h, w, c = [], 120, 160, 1
  for f, k in zip(FILTERS, KERNELS):
    shapes.append((h, w, c, f, k))
    h, w, c = (h - k + 1) // 2, (w - k + 1) // 2, f
  out = []
  for i, (h, w, c, f, k) in enumerate(shapes):
    conv, pool = keras.layers.Conv2D(f, k, activation="relu"), keras.layers.MaxPooling2D(2)
    x = tf.constant(np.random.default_rng(i).random((32, h, w, c), np.float32))
    conv.build(x.shape)

    @tf.function(jit_compile=False)
    def step(x, conv=conv, pool=pool, first=i == 0):
      with tf.GradientTape() as tape:
        tape.watch(x)
        y = tf.reduce_sum(pool(conv(x)))
      return tape.gradient(y, conv.trainable_variables + ([] if first else [x]))

    step(x)
    times = []
    for _ in range(repeats):
      t0 = time.perf_counter()
      for _ in range(50):
        grads = step(x)
      _ = [g.numpy() for g in grads]
      times.append((time.perf_counter() - t0) / 50 * 1e3)
    out.append(float(np.median(times)))
  return out


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--steps", type=int, default=200)
  parser.add_argument("--repeats", type=int, default=1)
  parser.add_argument("--blocks", action="store_true", help="also time each block alone")
  args = parser.parse_args()
  result = {"tensorflow": tf.__version__, "keras": keras.__version__, "fit": fit_rate(args.steps, args.repeats)}
  if args.blocks:
    result["blocks_ms"] = block_times(5)
  print(json.dumps(result))


if __name__ == "__main__":
  main()
