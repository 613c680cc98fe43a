"""Evaluation reports: report.json, flights.csv / flights.json, PNG charts and report.md.

Everything here is a pure function of the flight records (tello_mj.pipeline.evaluate), so the same flights
give byte-identical reports. Timings are kept out of report.json (they go to timing.json).
"""

import csv
import io
import math
import pathlib

import cv2
import numpy as np

from tello_mj.pipeline import files, plots
from tello_mj.pipeline.flight import OUTCOMES, evaluation_rng
from tello_mj.sim import scene, topdown

COLOURS = {"landed_on_platform": (60, 160, 60), "crashed": (40, 40, 210),
           "landed_outside": (0, 150, 230), "did_not_land": (150, 150, 150),
           "unreachable": (120, 60, 120)}  # BGR
CSV_FIELDS = ("flight", "seed", "redraws", "n_obstacles", "obstacle_volume", "start_distance",
              "end_distance", "flight_length", "optimal_length", "refused", "outcome")  # (optimal_length:
# the records' `bfs_length`, which flights.json keeps)
OLS_TERMS = ("intercept", "n_obstacles", "obstacle_volume", "start_distance")
EFFICIENT = 1.2  # a successful flight is efficient when its length is within 20% of the optimal length
# (`bfs_length` in the records: the oracle's optimal path, found by an A* search, in commands)
LENGTH_BUCKETS = ((0, 20, "<= 20"), (21, 30, "21-30"), (31, 40, "31-40"), (41, 10_000, "> 40"))  # optimal commands


def by_look(scores: dict) -> str:
  """" (drawn looks X%, grey twins Y%)": a recurrent pilot's set accuracy on either kind of flight of a
  dagger --twins dataset (train_jax.sequences.evaluate), or "" where its scores have none."""
  if "set_accuracy_looks" not in scores:
    return ""
  return (f" (drawn looks {100 * scores['set_accuracy_looks']:.1f}%, "
          f"grey twins {100 * scores['set_accuracy_grey_twins']:.1f}%)")


def dagger_curve(rounds: list[dict]) -> np.ndarray:
  """dagger.png: landed on the platform and crashed on each DAgger round's test flights, by labelled samples."""
  series = [(f"{name} %", [(r["samples"], 100 * r["outcomes"][outcome]) for r in rounds], COLOURS[outcome])
            for name, outcome in (("landed on platform", "landed_on_platform"), ("crashed", "crashed"))]
  return plots.scatter(series, "DAgger: test flights by labelled samples", "labelled samples", "% of test flights",
                       connect=True, y_max=100.0)


def ols(x: np.ndarray, y: np.ndarray, names) -> dict:
  """Least squares of y on the columns of x (include a column of ones for an intercept).

  Returns {name: {"coef", "std_err", "t", "p"}}; p is two-sided from the normal approximation.
  Standard errors are None when x is rank-deficient (e.g. every flight had the same obstacle count).
  """
  x, y = np.asarray(x, float), np.asarray(y, float)
  n, k = x.shape
  coef, _, rank, _ = np.linalg.lstsq(x, y, rcond=None)
  out = {}
  if rank < k or n <= k:
    return {name: {"coef": float(c), "std_err": None, "t": None, "p": None} for name, c in zip(names, coef)}
  residual = y - x @ coef
  sigma2 = float(residual @ residual) / (n - k)
  se = np.sqrt(np.diag(sigma2 * np.linalg.inv(x.T @ x)))
  for name, c, s in zip(names, coef, se):
    if s > 0:
      t = float(c / s)
      out[name] = {"coef": float(c), "std_err": float(s), "t": t, "p": math.erfc(abs(t) / math.sqrt(2))}
    else:  # a perfect fit
      out[name] = {"coef": float(c), "std_err": 0.0, "t": None, "p": None}
  return out


def summarize(records: list[dict], meta: dict) -> dict:
  """The report.json contents: `meta` (what was flown) plus outcome shares and the analyses.

  Outcome shares count every room; the analyses count the flown ones (not the unreachable rooms
  of `eval --scenes`). `redrawn_rooms`: random rooms drawn again because the search found no path.
  """
  n = len(records)
  counts = {o: sum(r["outcome"] == o for r in records) for o in OUTCOMES}
  records = [r for r in records if r["outcome"] != "unreachable"]
  by_obstacles = []
  for count in range(11):
    group = [r for r in records if r["n_obstacles"] == count]
    landed = sum(r["outcome"] == "landed_on_platform" for r in group)
    by_obstacles.append({"obstacles": count, "flights": len(group),
                         "landed_on_platform": landed / len(group) if group else None})
  x = np.array([[1.0, r["n_obstacles"], r["obstacle_volume"], r["start_distance"]] for r in records]).reshape(-1, 4)
  y = np.array([r["outcome"] == "landed_on_platform" for r in records], float)
  good = [r for r in records if r["outcome"] == "landed_on_platform"]
  efficient = sum(r["flight_length"] <= EFFICIENT * r["bfs_length"] for r in good)
  return {
      **meta,
      "flights": n,
      "outcomes": {o: counts[o] / n for o in OUTCOMES},
      "counts": counts,
      "by_obstacles": by_obstacles,
      "ols": ols(x, y, OLS_TERMS),
      "within_20_percent_of_bfs": efficient / len(good) if good else None,
      "mean_flight_length": float(np.mean([r["flight_length"] for r in records])) if records else None,
      "mean_bfs_length": float(np.mean([r["bfs_length"] for r in records])) if records else None,
      "refused_commands": sum(r["refused"] for r in records),
      "redrawn_rooms": sum(r["redraws"] for r in records),
  }


def scene_of(record: dict, room, split: str = "test") -> scene.SceneParams:
  """The scene a record of `split` flew: its scene file, or redrawn from its seed words."""
  without = tuple(record.get("without", ()))
  if "scene_file" in record:
    return scene.load_scene(record["scene_file"], without=without)
  rng = evaluation_rng(record["seed"], record["flight"], split)
  for _ in range(record["redraws"] + 1):
    params = scene.sample_scene(room, rng, appearance=record.get("appearance", "default"),
                                without=without)
  return params


def trajectory_grid(records: list[dict], room, per_outcome: int = 4, columns: int = 4,
                    split: str = "test") -> np.ndarray:
  """Top-down maps of up to `per_outcome` flights of each outcome (the first ones), in a grid."""
  chosen = []
  for o in OUTCOMES:
    chosen += [r for r in records if r["outcome"] == o][:per_outcome]
  chosen.sort(key=lambda r: r["flight"])
  tiles = []
  for r in chosen:
    params = scene_of(r, room, split)
    path = np.array(r["trajectory"])
    tile = topdown.draw_map(params, pose=tuple(path[-1, [0, 1, 3]]), trajectory=path, scale=70)
    cv2.rectangle(tile, (0, 0), (tile.shape[1] - 1, tile.shape[0] - 1), COLOURS[r["outcome"]], 6)
    cv2.putText(tile, f"#{r['flight']} {r['outcome'].replace('_', ' ')}", (10, 26),
                cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    tiles.append(tile)
  if not tiles:
    return np.full((100, 100, 3), 255, np.uint8)
  h, w = tiles[0].shape[:2]
  rows = math.ceil(len(tiles) / columns)
  grid = np.full((rows * h, min(columns, len(tiles)) * w, 3), 255, np.uint8)
  for i, tile in enumerate(tiles):
    grid[(i // columns) * h:(i // columns + 1) * h, (i % columns) * w:(i % columns + 1) * w] = tile
  return grid


def pictures(records: list[dict], report: dict, room, split: str = "test") -> dict[str, np.ndarray]:
  """The report's PNGs by file name (unreachable rooms, not flown, only in the outcome bars)."""
  shown = OUTCOMES if report["counts"]["unreachable"] else OUTCOMES[:-1]
  counts = [report["counts"][o] for o in shown]
  names = ["on platform", "crashed", "outside", "no landing", "unreachable"][:len(shown)]
  records = [r for r in records if r["outcome"] != "unreachable"]
  groups = report["by_obstacles"]
  rate = plots.rate_chart([g["landed_on_platform"] for g in groups],
                          [f"{100 * g['landed_on_platform']:.0f}%/{g['flights']}" if g["flights"] else ""
                           for g in groups], [str(g["obstacles"]) for g in groups],
                          "landed on platform by obstacle count (share / flights)")

  def by_outcome(fx, fy):
    return [(o.replace("_", " "), [(fx(r), fy(r)) for r in records if r["outcome"] == o], COLOURS[o])
            for o in OUTCOMES[:-1]]

  return {
      "outcomes.png": plots.bar_chart(counts, names, f"outcomes of {sum(counts)} rooms" if len(shown) > 4
                                      else f"outcomes of {len(records)} flights"),
      "by_obstacles.png": rate,
      "distances.png": plots.scatter(by_outcome(lambda r: r["start_distance"], lambda r: r["end_distance"]),
                                     "distance to the platform centre", "start distance (m)",
                                     "end distance (m)"),
      "lengths.png": plots.scatter(by_outcome(lambda r: r["bfs_length"], lambda r: r["flight_length"]),
                                   "flight length vs optimal length", "optimal length (commands)",
                                   "flight length (commands)", lines=((1.0, "= optimal"), (EFFICIENT, "+20%"))),
      "trajectories.png": trajectory_grid(records, room, split=split),
  }


def markdown(report: dict) -> str:
  """report.md: the tables and the pictures."""
  split = report.get("config", {}).get("split", "test")
  rooms = "" if split == "test" else f" ({split} rooms)"
  title = f"{report.get('policy', 'policy')}, {report['flights']} flights, seed {report.get('seed')}{rooms}"
  lines = [f"# Evaluation: {title}",
           "", "| outcome | flights | share |", "|---|---:|---:|"]
  for o in OUTCOMES:
    lines.append(f"| {o.replace('_', ' ')} | {report['counts'][o]} | {100 * report['outcomes'][o]:.1f}% |")
  within = report["within_20_percent_of_bfs"]

  def fmt(v, spec):
    return "-" if v is None else format(v, spec)

  scenes = report.get("config", {}).get("scenes")
  redrawn, unreachable = report.get("redrawn_rooms", 0), report["counts"]["unreachable"]
  rooms = (f"{unreachable} of the given rooms {'has' if unreachable == 1 else 'have'} no path to the platform "
           "(not flown)." if scenes else
           f"{redrawn} random room{'' if redrawn == 1 else 's'} without a path {'was' if redrawn == 1 else 'were'} "
           "drawn again.")
  lines += ["", f"Successful flights within 20% of the optimal length: "
            f"{'-' if within is None else f'{100 * within:.1f}%'}. Mean flight length "
            f"{fmt(report['mean_flight_length'], '.1f')} commands (optimal {fmt(report['mean_bfs_length'], '.1f')}); "
            f"{report['refused_commands']} commands refused by the SDK. {rooms}", "",
            "![outcomes](outcomes.png)", "", "## By obstacle count", "",
            "| obstacles | flights | landed on platform |", "|---:|---:|---:|"]
  for g in report["by_obstacles"]:
    share = "-" if g["landed_on_platform"] is None else f"{100 * g['landed_on_platform']:.1f}%"
    lines.append(f"| {g['obstacles']} | {g['flights']} | {share} |")
  lines += ["", "![by obstacle count](by_obstacles.png)", "",
            "## OLS: landed on platform (0/1) on scene difficulty", "",
            "| term | coef | std err | t | p |", "|---|---:|---:|---:|---:|"]

  for name, row in report["ols"].items():
    lines.append(f"| {name} | {row['coef']:.4f} | {fmt(row['std_err'], '.4f')} | {fmt(row['t'], '.2f')} "
                 f"| {fmt(row['p'], '.3g')} |")
  lines += ["", "## Pictures", "", "![start vs end distance](distances.png)", "",
            "![flight vs optimal length](lengths.png)", "", "![trajectories](trajectories.png)", ""]
  return "\n".join(lines)


def write(records: list[dict], meta: dict, out, room, split: str = "test") -> dict:
  """Writes report.json, flights.csv, flights.json, the PNGs and report.md into `out` for records of
  the evaluation `split`."""
  out = pathlib.Path(out)
  out.mkdir(parents=True, exist_ok=True)
  report = summarize(records, meta)
  files.write_json(out / "report.json", report)
  table = io.StringIO(newline="")
  given = any("scene_file" in r for r in records)  # `eval --scenes`: which room each row flew
  writer = csv.DictWriter(table, CSV_FIELDS + (("scene_file",) if given else ()), extrasaction="ignore")
  writer.writeheader()
  writer.writerows({**r, "optimal_length": r["bfs_length"]} for r in records)
  files.write_text(out / "flights.csv", table.getvalue())
  files.write_json(out / "flights.json", [{k: v for k, v in r.items() if k != "seconds"} for r in records],
                   indent=None)
  for name, image in pictures(records, report, room, split).items():
    files.write_png(out / name, image)
  files.write_text(out / "report.md", markdown(report))
  return report
