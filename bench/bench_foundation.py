"""Foundation benchmarks: camera frames/s per preset (1 and 2 processes) and path checks/s.

Run with `make bench` (sets LP_NUM_THREADS=1 and MUJOCO_GL=egl). Prints a markdown section and
writes it into docs/benchmarks.md between its `foundation` markers. Medians of several runs.
"""

import argparse
import datetime
import multiprocessing as mp
import os
import platform
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from research import docs  # noqa: E402
from tello_mj.sim import camera, scene  # noqa: E402
from tello_mj.sim.config import CameraConfig, RoomConfig  # noqa: E402
from tello_mj.sim.drone import Drone  # noqa: E402

BEGIN, END = docs.markers("foundation")


def _flying_drone(seed: int = 0):
  params = scene.sample_scene(RoomConfig(), np.random.default_rng(seed), 10)
  model = scene.build_spec(params).compile()
  data = mujoco.MjData(model)
  drone = Drone(model, data)
  drone.takeoff()
  return model, data, drone


def render_fps(preset: str, frames: int, start_at: float | None = None, core: int | None = None):
  """Frames/s of grey 160x120 renders while the drone turns 10 deg between frames.

  With `start_at` (a time.time()), waits until then and returns the loop's (start, end) instead,
  so that concurrent processes can be timed over their common interval. `core` pins the process.
  """
  if core is not None:
    os.sched_setaffinity(0, {core % os.cpu_count()})
  model, data, drone = _flying_drone()
  with camera.Camera(model, CameraConfig(preset=preset)) as cam:
    for _ in range(20):
      cam.render(data)
    if start_at is not None:
      time.sleep(max(0.0, start_at - time.time()))
    start = time.time()
    for _ in range(frames):
      drone.cw(10)
      cam.render(data)
    end = time.time()
  return (start, end) if start_at is not None else frames / (end - start)


def process_fps(preset: str, frames: int, processes: int, pin: bool = True) -> float:
  """Frames/s of `processes` fresh processes rendering at once, from first start to last end.

  Process k is pinned to core k: unpinned, a single llvmpipe process with LP_NUM_THREADS=1 was
  measured here at ~690 frames/s against ~1,000 pinned (it migrates between the two cores).
  """
  ctx = mp.get_context("spawn")
  start_at = time.time() + 5.0
  with ctx.Pool(processes) as pool:
    spans = pool.starmap(render_fps, [(preset, frames, start_at, k if pin else None)
                                      for k in range(processes)], chunksize=1)
  return processes * frames / (max(e for _, e in spans) - min(s for s, _ in spans))


def checks_per_s(check, n: int) -> float:
  rng = np.random.default_rng(0)
  moves = [tuple(m) for m in rng.normal(size=(n, 3)) * 0.3]
  start = time.perf_counter()
  for move in moves:
    check(move)
  return n / (time.perf_counter() - start)


def ray_calls_per_s(model, data, n: int) -> float:
  groups, geomid = np.array([1, 1, 0, 0, 0, 0], np.uint8), np.zeros(1, np.int32)
  point, direction = np.array([1.0, 1.0, 1.0]), np.array([1.0, 0.0, 0.0])
  start = time.perf_counter()
  for _ in range(n):
    mujoco.mj_ray(model, data, point, direction, groups, 1, -1, geomid)
  return n / (time.perf_counter() - start)


def main():
  parser = argparse.ArgumentParser(description=__doc__)
  parser.add_argument("--frames", type=int, default=2000)
  parser.add_argument("--repeats", type=int, default=5)
  parser.add_argument("--no-write", action="store_true", help="print only")
  args = parser.parse_args()
  median = lambda f: statistics.median(f() for _ in range(args.repeats))  # noqa: E731
  rows = []
  for preset in camera.PRESETS:
    free = median(lambda: process_fps(preset, args.frames, 1, pin=False))
    one = median(lambda: process_fps(preset, args.frames, 1))
    two = median(lambda: process_fps(preset, args.frames, 2))
    rows.append(f"| {preset} | {free:,.0f} | {one:,.0f} | {two:,.0f} |")
    print(rows[-1], flush=True)
  model, data, drone = _flying_drone()
  n = 50_000
  cylinder = median(lambda: checks_per_s(drone.path_clear, n))
  box = median(lambda: checks_per_s(drone.box_path_clear, n // 5))
  rays = median(lambda: ray_calls_per_s(model, data, n))
  lines = [
      BEGIN,
      "## Foundation: rendering and path checks",
      "",
      f"{datetime.date.today()}, `make bench` (`bench/bench_foundation.py --frames {args.frames} "
      f"--repeats {args.repeats}`), {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
      f"MuJoCo {mujoco.__version__}, MUJOCO_GL={os.environ['MUJOCO_GL']}, "
      f"LP_NUM_THREADS={os.environ.get('LP_NUM_THREADS', 'unset')}. Medians of {args.repeats} runs.",
      "",
      "Grey 160x120 frames of a 10-obstacle room while the drone turns 10 deg between frames:",
      "",
      "| preset | 1 process, unpinned | 1 process, pinned | 2 processes pinned, together |",
      "|---|---|---|---|",
      *rows,
      "",
      "Path checks (random moves of ~0.5 m in the same room):",
      "",
      "| check | checks/s |",
      "|---|---|",
      f"| `Drone.path_clear` (1 ray against the grown room) | {cylinder:,.0f} |",
      f"| `Drone.box_path_clear` (3x3 rays from the leading box faces, reference) | {box:,.0f} |",
      f"| bare `mujoco.mj_ray` calls | {rays:,.0f} |",
      "",
      f"`path_clear` is {cylinder / box:.1f}x the box-ray reference measured in the same run.",
      END,
  ]
  section = "\n".join(lines)
  print(section)
  if not args.no_write:
    docs.write_section("foundation", section)


if __name__ == "__main__":
  main()
