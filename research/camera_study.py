"""The thesis's camera study, in small: one dataset per camera preset from the same flights, one model
each, test accuracy side by side with the thesis's table.

As in the thesis the rooms have no obstacles and every preset sees the same flights (the collection
seed fixes the flights; the camera does not change them). Unlike the thesis the images are 160x120,
and the network is the full one (with sensors and the previous commands), as used everywhere else.

    python -m research.camera_study --samples 10000 --epochs 10

Writes its section into docs/research/results.md between `camera` markers; runs go to --out.
"""

import argparse
import datetime
import json
import os
import pathlib
import platform
import time

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

from research import docs  # noqa: E402
from tello_mj.pipeline import collect  # noqa: E402
from tello_mj.sim.config import CameraConfig, RoomConfig  # noqa: E402
from train_jax import train  # noqa: E402

BEGIN, END = docs.markers("camera")
PRESETS = ("front", "bottom", "diagonal", "half", "fisheye")
THESIS = {"front": 67.6, "bottom": 60.5, "diagonal": 83.3, "half": 80.8, "fisheye": 87.9}


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--samples", type=int, default=10_000)
  parser.add_argument("--epochs", type=int, default=10)
  parser.add_argument("--workers", type=int, default=2)
  parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/camera-study"))
  args = parser.parse_args()
  room = RoomConfig(max_obstacles=0)
  rows = {}
  for preset in PRESETS:
    out = args.out / preset
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    config = collect.CollectConfig(samples=args.samples, seed=0, camera=CameraConfig(preset=preset), room=room)
    collect.run(config, out / "data.h5", workers=args.workers)
    t1 = time.perf_counter()
    result = train.fit(train.TrainConfig(epochs=args.epochs, patience=args.epochs), out / "data.h5", out / "run")
    t2 = time.perf_counter()
    test = result["test"]
    rows[preset] = {"accuracy": test["accuracy"], "macro_f1": test["macro_f1"],
                    "land_recall": test["per_class"]["land"]["recall"],
                    "forward_recall": test["per_class"]["forward"]["recall"],
                    "epochs": result["epochs"], "collect_s": t1 - t0, "train_s": t2 - t1}
    print(preset, json.dumps(rows[preset]), flush=True)
  (args.out / "camera_study.json").write_text(json.dumps(rows, indent=2) + "\n")
  lines = [BEGIN, "## Camera study (small)", "",
           f"{datetime.date.today()}, `python -m research.camera_study --samples {args.samples} --epochs "
           f"{args.epochs}` on {platform.machine()}, {os.cpu_count()} cores (CPU only). Each preset: "
           f"{args.samples:,} samples from the same flights (collection seed 0, rooms without obstacles), "
           f"70/15/15 split by flight, {args.epochs} epochs at batch 32; test-split numbers of the epoch "
           "with the best validation macro-F1. The thesis: 10,000 samples, 280x210 images, an image-only "
           "network, 20 epochs, 70/30 split.", "",
           "| camera | thesis accuracy | accuracy | macro-F1 | land recall | forward recall |",
           "|---|---:|---:|---:|---:|---:|"]
  for preset, r in rows.items():
    lines.append(f"| {preset} | {THESIS[preset]:.1f}% | {100 * r['accuracy']:.1f}% | "
                 f"{100 * r['macro_f1']:.1f}% | {100 * r['land_recall']:.1f}% | "
                 f"{100 * r['forward_recall']:.1f}% |")
  lines.append(END)
  docs.write_section("camera", "\n".join(lines), docs.RESULTS)


if __name__ == "__main__":
  main()
