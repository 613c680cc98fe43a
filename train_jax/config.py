"""TrainConfig: every setting of a training run, checked where it is made. It needs no learning
library, so tello_mj.pipeline.dagger.DaggerConfig holds one and hands it to the learner as it is."""

import dataclasses

from tello_mj.choices import ARCHS, BLUR_ON, INPUT_NORMS, TARGETS

FILTERS = (8, 16, 8, 32)  # the thesis encoder's four convolutions
KERNELS = (3, 3, 5, 7)  # their kernel sizes
BATCH = {"recurrent": 8}  # a batch's default size where the arch has its own (whole flights); else 32


def check_filters(filters, kernels=KERNELS) -> None:
  """An encoder's filters: one positive count for each of its convolutions."""
  if len(filters) != len(kernels) or not all(isinstance(f, int) and f > 0 for f in filters):
    raise ValueError(f"filters must be {len(kernels)} positive counts (one for each convolution), "
                     f"got {tuple(filters)}")


@dataclasses.dataclass(frozen=True)
class TrainConfig:
  epochs: int = 100
  batch: int | None = None  # samples a step (None: 32), or whole flights for arch "recurrent" (None: 8)
  patience: int = 10  # epochs without a better validation score before stopping
  seed: int = 0
  lr: float = 1e-3
  class_weights: tuple = (8.0, 8.0, 1.0, 1.6, 1.6)  # takeoff, land, forward, cw, ccw
  l2: float = 0.005
  cache_bytes: int = 4 << 30  # a training split at most this big is held in memory
  bf16: bool = False
  target: str = "label"  # "label": the search's command; "set": any command of its optimal set
  arch: str = "thesis"  # "thesis": the thesis CNN on one step; "recurrent": train_jax.recurrent on
  # whole flights; "history": the thesis CNN with more of the flight's past (train_jax.history)
  hidden: int = 64  # GRU state size (arch "recurrent")
  prev_commands: int = 2  # previous commands in the recurrent network's input: 2, or 0 (memory only)
  history: int = 8  # previous commands in the input (arch "history"; the thesis network has 2)
  frames: int = 1  # stacked frames (arch "history")
  augment: bool = False  # photometric augmentation of training images (train_jax.augment)
  augment_blur: float = 0.0  # with augment: the largest lens blur it draws (sigma, pixels; 0: none)
  augment_blur_on: str = "all"  # or "looks": the grey twins of a dagger run with twins stay sharp (BLUR_ON)
  filters: tuple = FILTERS  # the encoder's four convolutions (every arch)
  consistency: float = 0.0  # "recurrent": weight of the KL from each flight's grey twin's policy to its
  # own (sequences.twin_kl; a dataset of dagger twins); 0: none
  input_norm: str = "none"  # "recurrent": the fixed filter before its encoder (train_jax.contrast)

  def __post_init__(self):
    for name in ("epochs", "patience", "hidden", "frames"):
      if getattr(self, name) <= 0:
        raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
    if self.batch is not None and self.batch <= 0:
      raise ValueError(f"batch must be positive, got {self.batch}")
    if self.target not in TARGETS:
      raise ValueError(f"target must be one of {', '.join(TARGETS)}, got {self.target!r}")
    if self.arch not in ARCHS:
      raise ValueError(f"arch must be one of {', '.join(ARCHS)}, got {self.arch!r}")
    if self.arch != "thesis" and self.bf16:
      raise ValueError("bf16 is for the thesis network only")
    if self.history < 2:
      raise ValueError(f"history must be at least 2 commands, got {self.history}")
    if self.prev_commands not in (0, 2):
      raise ValueError(f"prev_commands must be 0 or 2, got {self.prev_commands}")
    if self.augment_blur < 0 or (self.augment_blur and not self.augment):
      raise ValueError(f"augment_blur must be non-negative and needs augment, got {self.augment_blur}")
    if self.augment_blur_on not in BLUR_ON:
      raise ValueError(f"augment_blur_on must be one of {', '.join(BLUR_ON)}, got {self.augment_blur_on!r}")
    if self.augment_blur_on == "looks" and not (self.augment_blur > 0 and self.arch == "recurrent"):
      raise ValueError("augment_blur_on 'looks' needs augment_blur and arch 'recurrent'")
    if not (self.lr > 0 and self.l2 >= 0):
      raise ValueError(f"lr must be positive and l2 non-negative, got lr {self.lr}, l2 {self.l2}")
    if self.consistency < 0 or (self.consistency and self.arch != "recurrent"):
      raise ValueError(f"consistency must be non-negative and is for arch 'recurrent', got {self.consistency}")
    if self.consistency and self.batch_size % 2:
      raise ValueError(f"consistency puts each flight and its twin in one batch: give an even batch, "
                       f"not {self.batch_size}")
    if self.input_norm not in INPUT_NORMS:
      raise ValueError(f"input_norm must be one of {', '.join(INPUT_NORMS)}, got {self.input_norm!r}")
    if self.input_norm != "none" and self.arch != "recurrent":
      raise ValueError(f"input_norm {self.input_norm!r} is for arch 'recurrent' only, not for arch {self.arch!r}")
    check_filters(self.filters)
    object.__setattr__(self, "filters", tuple(self.filters))  # a list compares unequal to the default

  def settings(self) -> dict:
    """What the trained weights depend on: every field but the memory cache, `batch` resolved."""
    fields = {k: v for k, v in dataclasses.asdict(self).items() if k != "cache_bytes"}
    return {**fields, "batch": self.batch_size}

  @property
  def batch_size(self) -> int:
    """`batch`, or the arch's default where it is None."""
    return self.batch if self.batch is not None else BATCH.get(self.arch, 32)
