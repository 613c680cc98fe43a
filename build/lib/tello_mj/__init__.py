"""tello-mj: a MuJoCo simulator of the DJI Tello and a vision pipeline that learns to land it."""

__version__ = "0.1.0"
