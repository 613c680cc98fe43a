"""The shipped models, each a directory that `--model` (and `train_jax.policy.ModelPolicy`) takes:
model.npz, its card model.json (what it reads and how it was trained) and README.md."""

import pathlib

DIRECTORY = pathlib.Path(__file__).resolve().parent
SHIPPED_MODEL = DIRECTORY / "tello-fisheye"  # the default pilot (the recurrent one)
RANDOM_MODEL = DIRECTORY / "tello-fisheye-random"  # the pilot for rooms of any look
THESIS_MODEL = DIRECTORY / "tello-fisheye-thesis"  # the thesis network, for the reproduction table
