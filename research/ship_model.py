"""Copies a trained run into tello_mj/models/NAME/ with a model card built from its files.

    python -m research.ship_model --run runs/ship/model --eval reports/shipped --name tello-fisheye \
        --how "tello-mj collect ... && tello-mj train ..." [--looks ROW]

The card (README.md) quotes model.json, metrics.json, history.json and the evaluation's
report.json / timing.json (and, with `--looks`, a row of the appearance study's measurements);
nothing in it is typed by hand. Shipping the default name (tello-fisheye) also writes section
`shipped` of docs/research/results.md.
"""

import argparse
import json
import pathlib
import shutil

from research import docs, looks
from tello_mj.pipeline import report

ROOT = pathlib.Path(__file__).resolve().parent.parent
OUTCOMES = ("landed_on_platform", "crashed", "landed_outside", "did_not_land")  # a card's table columns
LOOKS = {"default": "the grey room", "random": "textures, colours, lights and camera effects drawn per room",
         "heldout": "the held-out family", "mixed": "half the rooms grey, half drawn as `random`",
         looks.DARKFLOOR: "drawn as `random`, half the rooms' floors painted darker",
         looks.VARIED: "drawn as `random`, its textures from a bank five times as wide"}


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--run", type=pathlib.Path, required=True)
  parser.add_argument("--eval", type=pathlib.Path, required=True, help="an `eval` output directory")
  parser.add_argument("--name", default="tello-fisheye")
  parser.add_argument("--how", required=True, help="the commands that made the run")
  parser.add_argument("--note", default="", help="a paragraph for the card (how it was stopped, ...)")
  parser.add_argument("--looks", metavar="ROW", help="a row of research/measurements/appearance.json: the card "
                      "gives its landings under every look")
  args = parser.parse_args()
  card = json.loads((args.run / "model.json").read_text())
  test = json.loads((args.run / "metrics.json").read_text())
  history = json.loads((args.run / "history.json").read_text())
  rep = json.loads((args.eval / "report.json").read_text())
  timing = json.loads((args.eval / "timing.json").read_text())
  out = ROOT / "tello_mj" / "models" / args.name
  out.mkdir(parents=True, exist_ok=True)
  if args.run.resolve() != out.resolve():  # (re-carding a shipped model: --run is its own folder)
    for name in ("model.npz", "model.json", "metrics.json", "history.json"):
      shutil.copy(args.run / name, out / name)
  score = card.get("selected_by", "val_macro_f1")  # cards before `target` chose by macro-F1
  best = max(history, key=lambda h: h[score])
  ds, tr = card["dataset"], card["train"]
  lines = [
      f"# Model card: {args.name}", "",
      f"{_network(card)}, made by the commands below. " + (
          "`tello-mj eval` and `tello-mj fly` fly it when no `--model` is given." if args.name == "tello-fisheye"
          else f"Fly it with `--model tello_mj/models/{args.name}`."), "",
      "## How it was made", "", "```", args.how, "```", "",
      f"- Dataset: {ds['samples']:,} samples in {ds['flights']:,} flights, camera "
      f"`{card['camera'].get('preset')}` {card['input']['width']}x{card['input']['height']}, dataset "
      f"hash `{ds['hash'][:16]}`.",
      f"- Looks: trained in rooms of the `{card.get('appearance', 'default')}` appearance "
      f"({LOOKS[card.get('appearance', 'default')]}; docs/research/results.md, \"Room looks\", flies the shipped "
      "models under every look).",
      f"- Training: seed {tr['seed']}, batch {tr['batch']}"
      f"{' whole flights' if card.get('kind') == 'recurrent' else ''}, lr {tr['lr']}, class weights "
      f"{tr['class_weights']}, L2 {tr['l2']}, patience {tr['patience']}; {card['epochs']} epochs run, "
      f"best {score.replace('val_', 'validation ').replace('_', ' ').replace('macro f1', 'macro-F1')} "
      f"{100 * card['best_' + score]:.2f}% at epoch {best['epoch']} of the last training; "
      f"{sum(h['seconds'] for h in history) / 60:.0f} minutes of training on a 2-core CPU{_rounds(args.run)}.", "",
      *([args.note, ""] if args.note else []),
      "## Test split", "",
      f"Accuracy {100 * test['accuracy']:.2f}%, macro-F1 {100 * test['macro_f1']:.2f}%, set accuracy "
      f"{100 * test.get('set_accuracy', test['accuracy']):.2f}% "
      "(thesis: macro-F1 93.60% with 100k samples).", "",
      "| command | precision | recall | F1 | samples |", "|---|---:|---:|---:|---:|"]
  for name, row in test["per_class"].items():
    lines.append(f"| {name} | {100 * row['precision']:.1f}% | {100 * row['recall']:.1f}% | "
                 f"{100 * row['f1']:.1f}% | {row['support']:,} |")
  o = rep["outcomes"]
  lines += ["", f"## Closed loop: `tello-mj eval --flights {rep['flights']} --seed {rep['seed']}`", "",
            "| landed on platform | crashed | landed outside | did not land |", "|---:|---:|---:|---:|",
            _outcome_cells(o), "",
            f"Thesis with 100k samples: 85.2% landed, 14.1% crashed. Rooms without obstacles: "
            f"{_share(rep['by_obstacles'][0])}. Successful flights within 20% of the optimal length: "
            f"{100 * rep['within_20_percent_of_bfs']:.1f}%. That evaluation took {timing['wall_s']:.0f} s "
            f"with {timing['workers']} workers (wall time of that run; docs/benchmarks.md times an idle "
            "machine).", ""]
  if args.looks:
    lines += _looks(args.looks)
  lines += _failures(json.loads((args.eval / "flights.json").read_text()))
  (out / "README.md").write_text("\n".join(lines))
  print(f"shipped {args.run} to {out}")
  if args.name == "tello-fisheye":  # the default model's section; a model shipped beside it has its card alone
    docs.write_section("shipped", _results_section(args, card, test, rep), docs.RESULTS)


def _results_section(args, card, test, rep) -> str:
  """docs/research/results.md: the shipped model beside the thesis."""
  begin, end = docs.markers("shipped")
  o, ds = rep["outcomes"], card["dataset"]
  lines = [begin, f"## The shipped model ({args.name}) beside the thesis", "",
           "| | thesis, 100k samples | thesis, 1M samples | tello-mj, "
           f"{ds['samples'] // 1000}k samples |", "|---|---:|---:|---:|",
           f"| test macro-F1 | 93.60% | - | {100 * test['macro_f1']:.2f}% |",
           f"| landed on platform | 85.2% | 87.8% | {100 * o['landed_on_platform']:.1f}% |",
           f"| crashed | 14.1% | 1.6% | {100 * o['crashed']:.1f}% |",
           f"| landed outside | - | - | {100 * o['landed_outside']:.1f}% |",
           f"| did not land | - | - | {100 * o['did_not_land']:.1f}% |",
           f"| landed, rooms without obstacles | 100% | 100% | {_share(rep['by_obstacles'][0])} |", "",
           f"{rep['flights']:,} test flights, seed {rep['seed']} (`tello-mj eval --flights {rep['flights']} "
           f"--seed {rep['seed']} --workers 2`). Success by obstacle count:", "",
           "| obstacles | " + " | ".join(str(g["obstacles"]) for g in rep["by_obstacles"]) + " |",
           "|---|" + "---:|" * len(rep["by_obstacles"]),
           "| flights | " + " | ".join(str(g["flights"]) for g in rep["by_obstacles"]) + " |",
           "| landed on platform | " + " | ".join(
               "-" if g["landed_on_platform"] is None else f"{100 * g['landed_on_platform']:.0f}%"
               for g in rep["by_obstacles"]) + " |", "",
           "OLS of landed on platform (0/1):", "", "| term | coef | std err | t | p |",
           "|---|---:|---:|---:|---:|"]
  for name, row in rep["ols"].items():
    lines.append(f"| {name} | {row['coef']:.4f} | {_num(row['std_err'], '.4f')} | {_num(row['t'], '.2f')} "
                 f"| {_num(row['p'], '.3g')} |")
  lines += ["", f"Successful flights within 20% of the optimal (BFS) length: "
            f"{100 * rep['within_20_percent_of_bfs']:.1f}% (thesis: 71%).", "",
            "Reproduce:", "", "```", args.how,
            f"tello-mj eval --model {args.run} --flights {rep['flights']} --seed {rep['seed']} "
            f"--workers 2 --out {args.eval}", "```", end]
  return "\n".join(lines)


def _rounds(run: pathlib.Path) -> str:
  """For a DAgger round's folder: the hours all its run's rounds trained (dagger_timing.json)."""
  timing = run.parent / "dagger_timing.json"
  if run.name.startswith("round_") and timing.exists():
    rounds = json.loads(timing.read_text())
    return f" (that round's; all {len(rounds)} rounds: {sum(r['train_s'] for r in rounds) / 3600:.2f} h)"
  return ""


def _looks(name: str) -> list[str]:
  """The card's "Under every look": row `name` of the appearance study's measurements, read by the
  study's own loader (its version check and older row names; imported here, as only --looks needs it)."""
  from research import appearance_study

  rows = appearance_study.load(appearance_study.MEASUREMENTS)["rows"]
  if name not in rows:
    raise SystemExit(f"{appearance_study.MEASUREMENTS.relative_to(ROOT)} has no row {name!r}; measure it with "
                     "research/appearance_study.py")
  row = rows[name]
  lines = ["## Under every look", "",
           f"The appearance study's row `{name}` (docs/research/results.md, \"Room looks\"; "
           f"measured {row['measured']}): "
           f"{row['flights']:,} test rooms (seed 0) under each look, the same rooms; `heldout` looks are never "
           f"drawn in training. On the study's {row['val_flights']:,} validation rooms (grey look) it landed "
           f"{100 * row['validation']['landed_on_platform']:.1f}%.", "",
           "| look | landed on platform | crashed | landed outside | did not land |", "|---|---:|---:|---:|---:|"]
  lines += [f"| {look} {_outcome_cells(o)}" for look, o in row["test"].items()]
  return lines + [""]


def _outcome_cells(o: dict) -> str:
  """A table row's cells of an evaluation's outcome shares: landed on platform, crashed, landed outside,
  did not land."""
  return "| " + " | ".join(f"{100 * o[k]:.1f}%" for k in OUTCOMES) + " |"


def _failures(records: list[dict]) -> list[str]:
  """The card's "Where it fails": the evaluation's outcomes by the room's optimal path length."""
  lines = ["## Where it fails", "", "The same flights by the room's optimal path length (commands); longer "
           "paths mostly lead round obstacles that hide the platform (docs/research/results.md, \"Memory: where the "
           "platform is out of view\").", "",
           "| optimal path | flights | landed on platform | crashed | landed outside | did not land |",
           "|---|---:|---:|---:|---:|---:|"]
  for low, high, name in report.LENGTH_BUCKETS:
    group = [r for r in records if r["bfs_length"] is not None and low <= r["bfs_length"] <= high]
    if group:
      lines.append(f"| {name} | {len(group)} | " + " | ".join(
          f"{100 * sum(r['outcome'] == o for r in group) / len(group):.1f}%" for o in OUTCOMES) + " |")
  return lines + [""]


def _network(card: dict) -> str:
  """What network a model.json describes, in words, with its parameter count."""
  arch, n = card["architecture"], f"{card['parameters']:,} parameters"
  filters = list(arch.get("filters", [8, 16, 8, 32]))
  wide = "" if filters == [8, 16, 8, 32] else f" with encoder filters {', '.join(map(str, filters))}"
  if card.get("kind") == "recurrent":
    encoder = "the thesis encoder" + wide.replace(" encoder", "")
    seen = {"none": "", "local": ", its frames through local contrast normalisation",
            "lowpass": ", its frames through a fixed Gaussian low-pass",
            "exposure": ", its frames through a fixed auto-exposure",
            "equalize": ", its frames' histograms equalised"}[arch.get("input_norm", "none")]
    return f"The recurrent pilot ({encoder} into a GRU of {arch['hidden']} units{seen}; {n})"
  if card.get("kind") == "history":
    return (f"The thesis network{wide} given the last {arch['n_prev']} commands and {arch.get('frames', 1)} "
            f"frame(s) ({n})")
  return f"The thesis network{wide} ({n})"


def _num(value, spec: str) -> str:
  return "-" if value is None else format(value, spec)


def _share(group: dict) -> str:
  if not group["flights"]:
    return "no such flights"
  return f"{100 * group['landed_on_platform']:.1f}% landed of {group['flights']}"


if __name__ == "__main__":
  main()
