"""The choices of config fields and command-line options, named once, in a module that imports
nothing (the command line offers them before it loads MuJoCo or JAX)."""

ARCHS = ("thesis", "recurrent", "history")  # train_jax.train.TrainConfig.arch
TARGETS = ("label", "set")  # TrainConfig.target: the search's command, or any command of its optimal set
INPUT_NORMS = ("none", "local", "lowpass", "exposure", "equalize")  # TrainConfig.input_norm (train_jax.contrast)
BLUR_ON = ("all", "looks")  # TrainConfig.augment_blur_on (train_jax.augment)
ORACLES = ("optimal", "searching", "teacher")  # tello_mj.pipeline.dagger.DaggerConfig.oracle
SEARCHING_PRESETS = ("fisheye", "front", "diagonal", "bottom")  # the single pinhole views the searching oracle sees
APPEARANCES = ("default", "random", "heldout", "mixed")  # tello_mj.sim.appearance.MODES, the looks offered by name
