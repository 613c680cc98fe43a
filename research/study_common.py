"""What the study scripts share: their measurement files (research/measurements/*.json, kept in git;
read with their version checked, written whole or not at all), training a run once, and the mark
of rows trained while other jobs shared the machine, and the name of the thesis network shipped
beside the default model."""

import json
import pathlib

SHARED_NOTE = "*: trained while other jobs shared the machine's two cores, so slower than alone."
THESIS = "tello-fisheye-thesis"  # the studies' row of tello_mj/models/tello-fisheye-thesis (was `shipped`)


def legacy_named(rows: dict) -> dict:
  """`rows` (keyed by model) in order, a key `shipped` (measured while the thesis network was the
  default model) named THESIS."""
  return {THESIS if k == "shipped" else k: v for k, v in rows.items()}


def load(path: pathlib.Path, version: int, empty: dict | None, redo: str) -> dict:
  """The measurement file at `path`; where there is none, `{"version": version, **empty}` (or, for
  `empty` None, SystemExit). SystemExit saying `redo` when it is another version."""
  if not path.exists():
    if empty is None:
      raise SystemExit(f"{path}: no measurement file; {redo}")
    return {"version": version, **empty}
  study = json.loads(path.read_text())
  if study.get("version") != version:
    raise SystemExit(f"{path} is version {study.get('version')}; this script reads version {version}: {redo}")
  return study


def save(path: pathlib.Path, study: dict, indent: int | None = 1) -> None:
  """Writes `study` to `path` through a temporary file, so an interrupted write loses nothing
  (`indent` None: on one line, for files of long columns)."""
  path.parent.mkdir(parents=True, exist_ok=True)
  tmp = path.with_suffix(".partial")
  tmp.write_text(json.dumps(study, indent=indent) + "\n")
  tmp.replace(path)


def add_row_options(parser, samples: int, measurements: pathlib.Path, flights: int = 1000,
                    flights_help: str | None = None) -> None:
  """The options of a study over appearance-study rows (`samples`: that study's budget): --samples,
  --epochs (for a row it must train), --flights, --workers, --out (the rows' folders),
  --measurements and --write-only."""
  parser.add_argument("--samples", type=int, default=samples, help="the rows' samples")
  parser.add_argument("--epochs", type=int, default=8, help="as the appearance study (a row it must train)")
  parser.add_argument("--flights", type=int, default=flights, help=flights_help)
  parser.add_argument("--workers", type=int, default=2)
  parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/appearance"))
  parser.add_argument("--measurements", type=pathlib.Path, default=measurements)
  parser.add_argument("--write-only", action="store_true",
                      help="write docs/research/results.md from the measurement file")


def measured_by(rows) -> str:
  """The runs that measured `rows` (each its date, command and machine), in order, as a section cites them."""
  runs = sorted({(r["measured"], r["command"], r["machine"]) for r in rows})
  return "; ".join(f"{date}, `{command}` on {machine} (CPU only)" for date, command, machine in runs)


def train_once(config, data: pathlib.Path, run: pathlib.Path) -> float:
  """Trains `run` on `data` with train_jax.train.TrainConfig `config` unless it finished (an
  interrupted run resumes); the seconds its epochs took."""
  from train_jax import train
  if not (run / "metrics.json").exists():
    train.fit(config, data, run, resume=(run / "checkpoint.npz").exists())
  return sum(e["seconds"] for e in json.loads((run / "history.json").read_text()))


def flight_records(model_dir: pathlib.Path, flights: int, split: str, workers: int,
                   into: pathlib.Path | None = None) -> list[dict]:
  """The flight records of `model_dir` on `flights` rooms of `split`, kept in `into` (default the
  model's folder) as records_{split}.json and read from there when present."""
  from train_jax.policy import ModelPolicy
  return kept_records((into or model_dir) / f"records_{split}.json", lambda: ModelPolicy(model_dir, "fisheye"),
                      flights, split, workers)


def kept_records(path: pathlib.Path, policy, flights: int, split: str, workers: int, progress=None) -> list[dict]:
  """The records of `policy()`'s flights on `flights` rooms of `split`, kept in `path` and read
  from there when present (then no policy is made)."""
  if path.exists():
    return json.loads(path.read_text())
  from tello_mj.pipeline import evaluate
  records = evaluate.run(evaluate.EvalConfig(flights=flights, split=split), policy(), workers=workers,
                         progress=progress)
  records = json.loads(json.dumps(records, default=float))
  path.parent.mkdir(parents=True, exist_ok=True)
  path.write_text(json.dumps(records))
  return records


def card_samples(model: pathlib.Path) -> int:
  """The labelled samples `model` was trained on, as its model.json (its card's data) says."""
  return json.loads((model / "model.json").read_text())["dataset"]["samples"]


def shared_mark(row: dict) -> str:
  return "*" if row.get("shared_machine") else ""


def shared_note(rows) -> list[str]:
  """The lines that explain `shared_mark`, where a row has it."""
  return ["", SHARED_NOTE] if any(row.get("shared_machine") for row in rows) else []
