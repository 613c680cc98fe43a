"""The simulator: random rooms (scene, stage), the drone and its SDK commands (drone), cameras
(camera, gl), top-down maps and previews, and the rig that holds a stage, a drone and a camera."""
