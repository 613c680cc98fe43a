"""Training batches of the thesis network: samples shuffled across flights, from memory when the
split fits, else streamed from the file."""

import numpy as np

from tello_mj.pipeline.dataset import Dataset, DatasetError


def check_batch(batch: int, n_samples: int, split: str, path) -> None:
  """ValueError, saying what to use, when `batch` is larger than the split's `n_samples` (every
  batch would be padded to it: the memory, for nothing)."""
  if batch > n_samples:
    raise ValueError(f"batch {batch:,} is larger than the {split} split ({n_samples:,} "
                     f"samples of {path}); use --batch {n_samples:,} or less")


class Batches:
  """Training batches per epoch: from memory when the split fits `cache_bytes`, else streamed.

  Epoch e is shuffled by `default_rng([seed, e])`, so a resumed run sees the same batches.
  """

  def __init__(self, data: Dataset, split: str, batch: int, seed: int, cache_bytes: int):
    self.data, self.split, self.batch, self.seed = data, split, batch, seed
    self.indices = data.split_indices(split)
    if not len(self.indices):
      raise DatasetError(f"the {split} split of {data.path} is empty; collect more flights")
    check_batch(batch, len(self.indices), split, data.path)
    row_bytes = int(np.prod(data.image_shape)) + 3 * 4 + 2 + 1 + 1
    self.cached = data.read(self.indices) if len(self.indices) * row_bytes <= cache_bytes else None

  def __len__(self) -> int:
    return len(self.indices)

  def epoch(self, e: int):
    rng = np.random.default_rng([self.seed, e])
    if self.cached is None:
      yield from self.data.batches(self.split, self.batch, rng)
      return
    order = rng.permutation(len(self.indices))
    for i in range(0, len(order), self.batch):
      take = order[i:i + self.batch]
      yield {k: v[take] for k, v in self.cached.items()}
