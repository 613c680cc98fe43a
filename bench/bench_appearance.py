"""Do room looks cost speed? Frames/s of the drone camera and collection samples/s with the default
look against `random`, `heldout` and `varied` looks, and the true fisheye's frames/s against the pinhole
`fisheye` preset, measured in one run.

    python -m bench.bench_appearance

Frames: rooms 0..--rooms-1, each loaded then rendered --frames times after takeoff (160x120 fisheye,
one process), counted with the loads and takeoffs (as collection meets them) and as the renders
alone; collection: `collect --samples --samples --single-labels` with one and with two
workers. Medians of --repeats runs, in alternating order. Writes its section into docs/benchmarks.md between
`appearance` markers.
"""

import argparse
import datetime
import os
import pathlib
import platform
import statistics
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from research import docs, looks  # noqa: E402
from tello_mj import actions  # noqa: E402
from tello_mj.pipeline import collect  # noqa: E402
from tello_mj.sim import scene  # noqa: E402
from tello_mj.sim.config import CameraConfig, DroneConfig, RoomConfig  # noqa: E402
from tello_mj.sim.rig import Rig  # noqa: E402

FAMILIES = ("default", "random", "heldout", looks.VARIED)  # the three families and the look with the widest bank


def frames_per_s(rig: Rig, family: str, rooms: int, frames: int) -> tuple[float, float]:
  """(frames/s with each room's load and takeoff counted, frames/s of the renders alone)."""
  params = [scene.sample_scene(RoomConfig(), np.random.default_rng(k), appearance=family) for k in range(rooms)]
  rendering = 0.0
  t0 = time.perf_counter()
  for p in params:
    rig.load(p)
    rig.drone.execute(actions.TAKEOFF)
    t1 = time.perf_counter()
    for _ in range(frames):
      rig.camera.render(rig.stage.data)
    rendering += time.perf_counter() - t1
  return rooms * frames / (time.perf_counter() - t0), rooms * frames / rendering


def samples_per_s(family: str, samples: int, workers: int = 1) -> float:
  with tempfile.TemporaryDirectory() as tmp:
    t0 = time.perf_counter()
    collect.run(collect.CollectConfig(samples=samples, optimal_sets=False, appearance=family),
                pathlib.Path(tmp) / "d.h5", workers=workers)
    return samples / (time.perf_counter() - t0)


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--rooms", type=int, default=40)
  parser.add_argument("--frames", type=int, default=20)
  parser.add_argument("--samples", type=int, default=2000)
  parser.add_argument("--repeats", type=int, default=3)
  parser.add_argument("--no-write", action="store_true")
  args = parser.parse_args()
  fps = {f: [] for f in FAMILIES}
  render_fps = {f: [] for f in FAMILIES}
  sps = {f: [] for f in FAMILIES}
  sps2 = {f: [] for f in FAMILIES}
  true_fps = []
  with Rig(RoomConfig(), DroneConfig(), CameraConfig()) as rig, \
       Rig(RoomConfig(), DroneConfig(), CameraConfig(preset="fisheye-true")) as true_rig:
    frames_per_s(rig, "random", 2, 2)  # warm-up
    frames_per_s(true_rig, "default", 2, 2)
    for r in range(args.repeats):
      for f in FAMILIES if r % 2 == 0 else FAMILIES[::-1]:
        with_loads, alone = frames_per_s(rig, f, args.rooms, args.frames)
        fps[f].append(with_loads)
        render_fps[f].append(alone)
      true_fps.append(frames_per_s(true_rig, "default", args.rooms, args.frames)[0])
  for r in range(args.repeats):
    for f in FAMILIES if r % 2 == 0 else FAMILIES[::-1]:
      sps[f].append(samples_per_s(f, args.samples))
      sps2[f].append(samples_per_s(f, args.samples, workers=2))
  # "vs default": the median of paired ratios (a look against default in the same repeat), which
  # resists the machine's drift between repeats better than a ratio of medians.
  ratios = {name: {f: statistics.median(a / b for a, b in zip(runs[f], runs["default"])) for f in FAMILIES}
            for name, runs in (("fps", fps), ("render", render_fps), ("sps", sps), ("sps2", sps2))}
  true_ratio = statistics.median(a / b for a, b in zip(true_fps, fps["default"]))
  fps = {f: statistics.median(v) for f, v in fps.items()}
  render_fps = {f: statistics.median(v) for f, v in render_fps.items()}
  true_fps = statistics.median(true_fps)
  sps = {f: statistics.median(v) for f, v in sps.items()}
  sps2 = {f: statistics.median(v) for f, v in sps2.items()}
  begin, end = docs.markers("appearance")
  lines = [begin, "## Room looks: rendering and collection speed", "",
           f"{datetime.date.today()}, `python -m bench.bench_appearance --rooms {args.rooms} --frames {args.frames} "
           f"--samples {args.samples} --repeats {args.repeats}` on {platform.machine()}, {os.cpu_count()} cores "
           f"(CPU rendering, EGL); medians of {args.repeats} runs in alternating order; \"vs default\": the median of "
           "the repeats' paired ratios.", "",
           f"| look | frames/s (160x120 fisheye, effects included; a room loaded every {args.frames}) | vs default | "
           "frames/s, the renders alone | vs default | collection samples/s (1 worker, single labels) | vs default | "
           "the same, 2 workers | vs default |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
  for f in FAMILIES:
    lines.append(f"| {f.rpartition(':')[2]} | {fps[f]:,.0f} | {ratios['fps'][f]:.2f}x | {render_fps[f]:,.0f} | "
                 f"{ratios['render'][f]:.2f}x | {sps[f]:,.0f} | "
                 f"{ratios['sps'][f]:.2f}x | {sps2[f]:,.0f} | {ratios['sps2'][f]:.2f}x |")
  lines += ["", f"`fisheye-true` (equidistant, five 128x128 cube faces remapped), default look: {true_fps:,.0f} "
            f"frames/s, {true_ratio:.2f}x the pinhole `fisheye`.", end]
  section = "\n".join(lines)
  print(section)
  if not args.no_write:
    docs.write_section("appearance", section)


if __name__ == "__main__":
  main()
