"""The lab: the studies behind docs/research/, their measurement files and the scripts that write the
docs' generated sections and pictures. Run from the repository root, e.g. `python -m research.memory_study
--write-only`. It uses only the public API of tello_mj and train_jax (docs/python-api.md)."""
