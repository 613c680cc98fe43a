"""tello-mj: a MuJoCo simulator of the DJI Tello and a vision pipeline that learns to land it.

Four parts, each importing only the ones before it:
  sim       rooms, the drone and its commands, cameras, the rig that holds them (MuJoCo)
  oracle    optimal paths: the search that labels data, its room maps, and the exact reference
  pipeline  the one flight loop and its policies, collection, datasets, evaluation, DAgger, reports
  sdk       the Tello SDK: the protocol on the simulator, a UDP server, a client, `fly --real`
`actions` (the five commands) comes before all of them; `envs` (Gymnasium, an optional extra) and
`cli` come after. Learning lives in the separate `train_jax` package.
"""

__version__ = "0.1.0"
