"""Does a pilot trained in one grey room depend on it? Models flown on the same 1,000 test rooms
under the default look, random looks and held-out looks (tello_mj.sim.appearance).

    python -m research.appearance_study --samples 25000 --epochs 8 --workers 2

Models: the shipped ones as they are (`tello-fisheye`, the default: the recurrent pilot;
`tello-fisheye-thesis`: the thesis network shipped before it, and beside it since); the thesis
network by behaviour cloning (`bc-*`: target set, seed 0, the best epoch by validation set
accuracy) on --samples oracle samples collected with `--appearance default` and with `--appearance
random` (collection seed 0: the same rooms' geometry); and the thesis network by DAgger
(`dagger-*`: --samples in 4 rounds, half of them the oracle's in round 0, --epochs a round, the
last round's model) with default and with random looks.
Each flies --flights test rooms (seed 0) under each look, and --val-flights validation rooms under
the default look: the one number a choice may look at (ship the randomised model if it lands within
one point of the shipped model there). A rerun reuses finished collections, trainings and
evaluations (out/...). `bc-default-augment`: as `bc-default`, trained with `train --augment`;
`recurrent-default` and `recurrent-random`: the recurrent pilot (hidden size 64, batches of 8
flights) by behaviour cloning on the same samples; `recurrent-dagger-*`: the recurrent pilot by
DAgger, as `dagger-*` (`-augment`: its rounds trained with `--augment`, one tone curve a flight);
`recurrent-search-dagger-random-augment`: the shipped model's recipe (DAgger with the searching
oracle) on random looks with `--augment`; `recurrent-wide-dagger-random-augment`: as
`recurrent-dagger-random-augment` with a wider image encoder (`--filters 16,32,32,32`);
`recurrent-tuned-dagger-random-augment`: as `recurrent-dagger-random-augment`, its round 0
trained from the shipped model's weights (`dagger --init`) rather than fresh ones;
`recurrent-tuned-search-dagger-random-augment`: the same with the searching oracle, the shipped
model's own (its round 0 clones the paths the shipped model learnt from, not the optimal ones);
`recurrent-tuned-teacher-dagger-random-augment`: as `recurrent-tuned-dagger-random-augment` with
the shipped model as the expert (`dagger --oracle teacher`: it labels each state with its own
command for the room's grey twin, and flies round 0); `recurrent-tuned-teacher-bc-random-augment`:
the teacher's own flights alone (one round of all the samples), and
`recurrent-tuned-teacher-bc-twins-random-augment` the same flights each written again with the
teacher's grey-twin frames (`dagger --twins`; at twice the samples, the same flights as the row
without twins at half of them); `recurrent-tuned-teacher-dagger-twins-random-augment`: the
teacher's DAgger with every round's flights written again so;
`recurrent-tuned-widened-dagger-random-augment`: as `recurrent-tuned-dagger-random-augment` with
wider last convolutions (`--filters WIDENED`), the shipped model's weights widened to them
(checkpoint.widen: the same commands at first, new channels that start silent);
`recurrent-tuned-teacher-bc-twins-consistency-random-augment`: `-bc-twins-` trained with
`--consistency CONSISTENCY` (a KL term tying each flight's commands to its twin's);
`recurrent-tuned-teacher-dagger-twins-lcn-random-augment`: `-dagger-twins-` with the pilot's frames
through local contrast normalisation (`--input-norm local`, train_jax/contrast.py);
`recurrent-tuned-teacher-dagger-twins-lowpass-random-augment`: the same through a fixed Gaussian
low-pass (`--input-norm lowpass`), `recurrent-tuned-teacher-dagger-twins-exposure-random-augment`
through a fixed auto-exposure (`--input-norm exposure`), and
`recurrent-tuned-widened-teacher-dagger-twins-exposure-random-augment` the last with the encoder
widened as `-widened-` (more room for the looks), and
`recurrent-tuned-teacher-dagger-twins-exposure-darkfloor-augment` the same unwidened in rooms of
`research.looks:darkfloor` (random looks, half the floors darker than either family paints one), and
`recurrent-tuned-teacher-dagger-twins-exposure-varied-augment` in rooms of `research.looks:varied`
(random looks, their textures from a bank five times as wide);
`recurrent-tuned-teacher-dagger-twins-exposure-heldout-augment`: the same in rooms of held-out
looks, a ceiling and never a candidate (trained on the looks it is tested on: how well this pilot
can fly held-out rooms at all), and `recurrent-tuned-widened-teacher-dagger-twins-exposure-heldout-augment`
the ceiling widened as `-widened-` (whether the encoder's width holds it down);
`recurrent-tuned-teacher-dagger-twins-equalize-random-augment`: `-dagger-twins-` with each frame's
histogram equalised (`--input-norm equalize`);
`recurrent-fisheyetrue-dagger-random-augment`: `recurrent-dagger-random-augment` through the
equidistant lens `fisheye-true` in training, validation and test flights (Row.lens: at the image's
centre it spends tan 75 deg / (75 deg in radians) = 2.85x the pinhole `fisheye`'s pixels a degree);
`recurrent-tuned-dagger-mixed-augment`: as
`recurrent-tuned-dagger-random-augment` in rooms half grey, half random
(`--appearance mixed`); `recurrent-tuned-dagger-random-augment-blur`: as
`recurrent-tuned-dagger-random-augment`, its augmentation blurring too (`--augment-blur`
BLUR: up to the random looks' 0.8 px; `-augment-blur-looks`: on the drawn looks' flights alone, their
grey twins sharp, `--augment-blur-on looks`); `recurrent-continued-dagger-random-augment`: DAgger
continued from the shipped model (`dagger --init --init-flies --lr CONTINUED_LR`): it flies round 0
itself, and every round trains from the last weights with a tenth of the usual step size.
Every figure the table prints goes to research/measurements/appearance.json (in git), so a later
run adds rows without the models of earlier ones; section `appearance` of docs/research/results.md is
written from it (`--write-only`: from the file alone). A row is keyed by its model, and by
`model@samples` where --samples is not the study's 25,000 (its folders in --out end in `-samples`);
`--seed S` (DAgger rows only) repeats a row from another DAgger seed (other round-0 rooms, flights,
batches and augmentation, and initial weights where they are fresh; the same test and validation
rooms), keyed `model+seedS`.
"""

import argparse
import dataclasses
import datetime
import fnmatch
import json
import os
import pathlib
import platform

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

from research import (
  docs,  # noqa: E402
  looks,  # noqa: E402
  study_common,  # noqa: E402
)
from research.memory_study import DAGGER_ROUNDS, dagger_run  # noqa: E402
from tello_mj.models import SHIPPED_MODEL, THESIS_MODEL  # noqa: E402
from tello_mj.pipeline import collect, evaluate, report  # noqa: E402
from tello_mj.sim import appearance  # noqa: E402
from tello_mj.sim.config import CameraConfig  # noqa: E402
from train_jax import contrast, train  # noqa: E402
from train_jax.policy import ModelPolicy  # noqa: E402

LOOKS = ("default", "random", "heldout")
SHIPPED = {"tello-fisheye": SHIPPED_MODEL, study_common.THESIS: THESIS_MODEL}  # flown as they are
BLUR = appearance.MAX_BLUR["random"]  # `*-augment-blur`: the augmentation's largest blur sigma (px)
CONSISTENCY = 1.0  # `-consistency-`: the weight of the KL to each flight's grey twin (train --consistency)
CONTINUED_LR = 1e-4  # `recurrent-continued-*`: Adam's step size (train's default: 1e-3)
WIDE = (16, 32, 32, 32)  # `recurrent-wide-*`: the encoder's filters (the thesis network's: 8, 16, 8, 32)
WIDENED = (8, 16, 32, 32)  # `-widened-`: the shipped model's encoder, its last two convolutions wider (4x their
# weights for ~1.9x a training step's time; 16, 32, 32, 32 takes ~4.7x)
RANDOMISED = ("random", "mixed", looks.DARKFLOOR, looks.VARIED)  # looks drawn at random (or half of them) for training


@dataclasses.dataclass(frozen=True)
class Row:
  """How a row's model is made. kind "shipped": flown as it ships; "bc": `look` rooms collected, then
  trained (`settings`: train.TrainConfig fields); "dagger": memory_study.dagger_run in `rounds` rounds
  in `look` rooms (`settings`: `daggered`'s, dagger.DaggerConfig fields). `lens`: the camera preset it
  trains and flies with (a row of another lens than the default's is never a candidate to ship)."""
  kind: str
  look: str = "default"
  settings: dict = dataclasses.field(default_factory=dict)
  rounds: int = DAGGER_ROUNDS
  lens: str = "fisheye"

  @property
  def ceiling(self) -> bool:
    """Trained on the held-out looks it is tested on: a ceiling for the others, never a candidate."""
    return self.look == "heldout"


def _recurrent(look: str, **settings) -> Row:
  return Row("dagger", look, {"arch": "recurrent", **settings})


_AUGMENT = {"augment": True}
_TUNED = {**_AUGMENT, "init": SHIPPED_MODEL}  # round 0 from the shipped model's weights
_TEACHER = {**_TUNED, "oracle": "teacher"}  # the shipped model labels each state by its grey twin
_TWINS = {**_TEACHER, "twins": True}  # and each flight is written again with its grey-twin frames
_EXPOSED = {**_TWINS, "input_norm": "exposure"}
ROWS = {  # name: its recipe, in the table's order
    "tello-fisheye": Row("shipped"), study_common.THESIS: Row("shipped"),
    "bc-default": Row("bc", "default"), "bc-random": Row("bc", "random"),
    "dagger-default": Row("dagger", "default"), "dagger-random": Row("dagger", "random"),
    "bc-default-augment": Row("bc", "default", _AUGMENT),
    "recurrent-default": Row("bc", "default", {"arch": "recurrent"}),
    "recurrent-random": Row("bc", "random", {"arch": "recurrent"}),
    "recurrent-dagger-default": _recurrent("default"),
    "recurrent-dagger-random": _recurrent("random"),
    "recurrent-dagger-random-augment": _recurrent("random", **_AUGMENT),
    "recurrent-search-dagger-random-augment": _recurrent("random", **_AUGMENT, oracle="searching"),
    "recurrent-wide-dagger-random-augment": _recurrent("random", **_AUGMENT, filters=WIDE),
    "recurrent-tuned-dagger-random-augment": _recurrent("random", **_TUNED),
    "recurrent-tuned-dagger-mixed-augment": _recurrent("mixed", **_TUNED),
    "recurrent-tuned-dagger-random-augment-blur": _recurrent("random", **_TUNED, augment_blur=BLUR),
    "recurrent-continued-dagger-random-augment": _recurrent("random", **_TUNED, init_flies=True, lr=CONTINUED_LR),
    "recurrent-tuned-search-dagger-random-augment": _recurrent("random", **_TUNED, oracle="searching"),
    "recurrent-tuned-teacher-dagger-random-augment": _recurrent("random", **_TEACHER),
    "recurrent-tuned-teacher-bc-random-augment": dataclasses.replace(_recurrent("random", **_TEACHER), rounds=1),
    "recurrent-tuned-teacher-bc-twins-random-augment": dataclasses.replace(_recurrent("random", **_TWINS), rounds=1),
    "recurrent-tuned-teacher-dagger-twins-random-augment": _recurrent("random", **_TWINS),
    "recurrent-tuned-teacher-bc-twins-consistency-random-augment": dataclasses.replace(
        _recurrent("random", **_TWINS, consistency=CONSISTENCY), rounds=1),
    "recurrent-tuned-widened-dagger-random-augment": _recurrent("random", **_TUNED, filters=WIDENED),
    "recurrent-tuned-teacher-dagger-twins-random-augment-blur": _recurrent("random", **_TWINS, augment_blur=BLUR),
    "recurrent-tuned-teacher-dagger-twins-lcn-random-augment": _recurrent("random", **_TWINS, input_norm="local"),
    "recurrent-tuned-teacher-dagger-twins-lowpass-random-augment": _recurrent("random", **_TWINS,
                                                                              input_norm="lowpass"),
    "recurrent-tuned-teacher-dagger-twins-exposure-random-augment": _recurrent("random", **_EXPOSED),
    "recurrent-tuned-teacher-dagger-twins-exposure-random-augment-blur": _recurrent("random", **_EXPOSED,
                                                                                    augment_blur=BLUR),
    "recurrent-tuned-teacher-dagger-twins-exposure-random-augment-blur-looks": _recurrent(
        "random", **_EXPOSED, augment_blur=BLUR, augment_blur_on="looks"),
    "recurrent-tuned-widened-teacher-dagger-twins-exposure-random-augment": _recurrent("random", **_EXPOSED,
                                                                                       filters=WIDENED),
    "recurrent-tuned-teacher-dagger-twins-exposure-darkfloor-augment": _recurrent(looks.DARKFLOOR, **_EXPOSED),
    "recurrent-tuned-teacher-dagger-twins-exposure-varied-augment": _recurrent(looks.VARIED, **_EXPOSED),
    "recurrent-tuned-teacher-dagger-twins-equalize-random-augment": _recurrent("random", **_TWINS,
                                                                               input_norm="equalize"),
    "recurrent-tuned-teacher-dagger-twins-exposure-heldout-augment": _recurrent("heldout", **_EXPOSED),
    "recurrent-fisheyetrue-dagger-random-augment": dataclasses.replace(_recurrent("random", **_AUGMENT),
                                                                       lens="fisheye-true"),
    "recurrent-tuned-widened-teacher-dagger-twins-exposure-heldout-augment": _recurrent("heldout", **_EXPOSED,
                                                                                        filters=WIDENED),
}
ORDER = tuple(ROWS)
TEACHER_BC = "recurrent-tuned-teacher-bc-"  # (the legend's) the teacher's flights alone: one round of all samples
CEILING = "-heldout-"  # (the legend's) the ceiling rows' names
LEGEND = (  # (a row-name pattern, fnmatch's; the legend's words for the recurrent rows that match it), in order
    ("recurrent-search-*", "`recurrent-search-dagger-*`: by DAgger with the searching oracle, as the shipped model"),
    ("recurrent-wide-*", f"`recurrent-wide-*`: with a wider image encoder (`--filters {','.join(map(str, WIDE))}`)"),
    ("recurrent-tuned-*", "`recurrent-tuned-*`: by DAgger whose round 0 trains from the shipped model's weights "
     "(`dagger --init`)"),
    ("recurrent-tuned-search-*", "`recurrent-tuned-search-*`: the same with the searching oracle"),
    ("recurrent-tuned-widened-*", "`recurrent-tuned-widened-*`: the same with "
     f"`--filters {','.join(map(str, WIDENED))}`, the shipped model's weights widened to them (its new channels start "
     "silent: the same commands at first)"),
    ("*-widened-teacher-*", "`-widened-teacher-`: the teacher's recipe below, so widened"),
    ("recurrent-tuned-teacher-*", "`recurrent-tuned-teacher-*`: the same with the shipped model as the expert, which "
     "labels each state by its grey twin (`dagger --oracle teacher`)"),
    (f"{TEACHER_BC}*", "`-teacher-bc-`: the teacher's own flights alone (one round of all the samples)"),
    ("*-twins-*", "`-twins-`: each written again with the teacher's grey-twin frames (`dagger --twins`: half the "
     "samples are twins)"),
    ("*-consistency-*", f"`-consistency-`: trained with `--consistency {CONSISTENCY:g}` (a KL term that ties each "
     "flight's commands to its twin's)"),
    ("recurrent-continued-*", "`recurrent-continued-*`: DAgger continued from the shipped model, which flies its "
     f"round 0 (`dagger --init --init-flies --lr {CONTINUED_LR:g}`)"),
    ("*-mixed-*", "`-mixed-`: in rooms half grey, half of random looks (`--appearance mixed`)"),
    ("*-darkfloor-*", "`-darkfloor-`: in rooms of random looks, half their floors painted darker than either family "
     "paints one (research.looks.darkfloor)"),
    ("*-varied-*", "`-varied-`: in rooms of random looks, their textures from a bank five times as wide "
     "(research.looks.varied)"),
    (f"*{CEILING}*", "`-heldout-`: in rooms of held-out looks (`--appearance heldout`), a ceiling: trained on the "
     "looks it is tested on, never a candidate to ship"),
    ("*-fisheyetrue-*", "`recurrent-fisheyetrue-*`: as `recurrent-dagger-*` through the equidistant lens "
     "(`--camera fisheye-true`: trained, validated and tested with it; never a candidate to ship beside the "
     "default, which flies `fisheye`)"),
    ("*-lcn-*", "`-lcn-`: its frames through local contrast normalisation (`--input-norm local`)"),
    ("*-lowpass-*", f"`-lowpass-`: its frames through a fixed Gaussian blur of sigma {contrast.LOWPASS_SIGMA} px "
     "(`--input-norm lowpass`)"),
    ("*-exposure-*", f"`-exposure-`: its frames through a fixed auto-exposure to a mean of {contrast.EXPOSURE_MEAN:g} "
     "grey levels (`--input-norm exposure`)"),
    ("*-equalize-*", "`-equalize-`: its frames' histograms equalised (`--input-norm equalize`)"),
    ("*dagger-random-augment", "`-augment`: with `--augment`"),
    ("*-augment-blur", f"`-augment-blur`: with `--augment --augment-blur {BLUR}` (blur as the random looks draw it, "
     "added to theirs)"),
    ("*-augment-blur-looks", "`-augment-blur-looks`: the same blur on the drawn looks' flights alone, their grey "
     "twins left sharp (`--augment-blur-on looks`)"),
)
TARGET = 0.95  # the held-out / default landings
VERSION = 1  # of the measurement file
SAMPLES = 25_000  # the study's sample budget: rows and folders at it carry no size in their names
MEASUREMENTS = pathlib.Path(__file__).resolve().parent / "measurements" / "appearance.json"


def outcomes(model: pathlib.Path, look: str, flights: int, split: str, workers: int, out: pathlib.Path,
             without: tuple = (), preset: str = "fisheye") -> dict:
  """The outcome shares of `model` on `flights` flights of `split` under `look` looks (less the
  parts `without`) through camera `preset`, kept in `out` so a rerun flies nothing again."""
  path = out / f"eval-{split}-{look}{''.join(f'-without-{p}' for p in without)}.json"
  if not path.exists():
    config = evaluate.EvalConfig(flights=flights, split=split, appearance=look, without=without,
                                 camera=CameraConfig(preset=preset))
    records = evaluate.run(config, ModelPolicy(model, preset), workers=workers)
    path.write_text(json.dumps(report.summarize(records, {})["outcomes"]))
  return json.loads(path.read_text())


def key(name: str, samples: int, seed: int = 0) -> str:
  """A row's key in the measurement file (and its folders' name in --out, `@` and `+` as `-`)."""
  return (name if samples == SAMPLES or name in SHIPPED else f"{name}@{samples}") + (f"+seed{seed}" if seed else "")


def held_out_ratio(test: dict) -> float:
  """Held-out over default landings of a row's test outcomes by look: the issue's target quantity."""
  return test["heldout"]["landed_on_platform"] / max(test["default"]["landed_on_platform"], 1e-9)


def recipe(row_key: str) -> Row:
  """The recipe of a row of the measurement file (its key: a row's name, `@samples`, `+seedS`)."""
  return ROWS[row_key.split("@")[0].split("+")[0]]


def lens(row_key: str) -> str:
  """The camera preset a row trains and flies with."""
  return recipe(row_key).lens


def trained_on_random_looks(row_key: str) -> bool:
  """A row trained on random looks (or half of them) through the default's lens: the candidates to
  ship beside the default."""
  row = recipe(row_key)
  return row.look in RANDOMISED and row.lens == "fisheye"


def folder(row_key: str) -> str:
  return row_key.replace("@", "-").replace("+", "-")


def _sized(args, name: str) -> pathlib.Path:
  return args.out / folder(key(name, args.samples, getattr(args, "seed", 0)))


def behaviour_cloned(args, look: str, augment: bool = False, arch: str = "thesis") -> tuple[pathlib.Path, float]:
  """A thesis network (or the recurrent pilot, hidden size 64) trained on --samples oracle samples
  of `look` rooms; its training seconds."""
  run = _sized(args, f"{'bc' if arch == 'thesis' else arch}-{look}{'-augment' if augment else ''}")
  data = _sized(args, f"data-{look}").with_suffix(".h5")
  collect.run(collect.CollectConfig(samples=args.samples, appearance=look), data, workers=args.workers)
  config = train.TrainConfig(epochs=args.epochs, patience=args.epochs, target="set", augment=augment, arch=arch,
                             batch=8 if arch == "recurrent" else 32)
  return run, study_common.train_once(config, data, run)


def daggered(args, name: str, look: str, arch: str = "thesis", augment: bool = False, oracle: str = "optimal",
             filters: tuple | None = None, init: pathlib.Path | None = None,
             augment_blur: float = 0.0, augment_blur_on: str = "all", init_flies: bool = False,
             lr: float = train.TrainConfig.lr, rounds: int = DAGGER_ROUNDS,
             twins: bool = False, consistency: float = 0.0, input_norm: str = "none",
             lens: str = "fisheye") -> tuple[pathlib.Path, float]:
  """Row `name`: a thesis network (or the recurrent pilot) by DAgger with --samples labelled samples
  of `look` rooms, as the memory study's `-dagger` rows (`oracle` "searching": its `-search-dagger`
  rows; `init`: round 0 trains from that model's weights, `init_flies`: which flies it; `lr`: the
  step size; `rounds` 1: round 0 alone, with all the samples; `twins`: the teacher's flights again
  with its grey-twin frames, `consistency` the weight of a loss tying each flight to its twin;
  `input_norm`: the pilot's input normalisation, train_jax.contrast; `augment_blur_on` "looks": the
  grey twins unblurred; `lens`: the camera preset): the last round's model and the seconds its
  rounds spent training."""
  settings = (({} if arch == "thesis" else {"arch": arch}) | ({"augment": True} if augment else {})
              | ({} if oracle == "optimal" else {"oracle": oracle}) | ({"filters": filters} if filters else {})
              | ({"teacher": str(SHIPPED_MODEL)} if oracle == "teacher" else {}) | ({"twins": True} if twins else {})
              | ({"consistency": consistency} if consistency else {})
              | ({} if input_norm == "none" else {"input_norm": input_norm})
              | ({"init": str(init)} if init else {}) | ({"augment_blur": augment_blur} if augment_blur else {})
              | ({} if lens == "fisheye" else {"camera": CameraConfig(preset=lens)})
              | ({} if augment_blur_on == "all" else {"augment_blur_on": augment_blur_on})
              | {"init_flies": init_flies, "lr": lr})  # (the run's identity leaves out their defaults)
  seed = getattr(args, "seed", 0)
  return dagger_run(_sized(args, name), args.samples, args.epochs, args.flights, args.workers, rounds, appearance=look,
                    **settings, **({"seed": seed} if seed else {}))


def trained(args, name: str) -> tuple[pathlib.Path, float | None]:
  """Row `name`'s model (trained into args.out where no finished run is there) and its training
  seconds (None for a shipped model). args: samples, epochs, flights, workers, out."""
  row = ROWS[name]
  if row.kind == "shipped":
    return SHIPPED[name], None
  if row.kind == "bc":
    return behaviour_cloned(args, row.look, **row.settings)
  return daggered(args, name, row.look, rounds=row.rounds, lens=row.lens, **row.settings)


def rows_named(models: str, write_only: bool = False) -> list[str]:
  """The rows a study's comma-separated --models names (none with --write-only); SystemExit naming
  the first that is not a row of this study (ORDER)."""
  names = [] if write_only else models.split(",")
  unknown = [n for n in names if n not in ORDER]
  if unknown:
    raise SystemExit(f"unknown model {unknown[0]!r}: one of {', '.join(ORDER)}")
  return names


def load(path: pathlib.Path) -> dict:
  """The measurement file ({"version", "rows"}), or an empty one where there is none (a row `shipped`,
  measured before the recurrent pilot shipped, is the thesis network's: `tello-fisheye-thesis`)."""
  study = study_common.load(path, VERSION, {"rows": {}}, "measure its rows again into a new file (--measurements)")
  study["rows"] = study_common.legacy_named(study["rows"])
  return study


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--samples", type=int, default=25_000)
  parser.add_argument("--epochs", type=int, default=8)
  parser.add_argument("--flights", type=int, default=1000)
  parser.add_argument("--val-flights", type=int, default=500)
  parser.add_argument("--workers", type=int, default=2)
  parser.add_argument("--models",
                      default="tello-fisheye,tello-fisheye-thesis,bc-default,bc-random,dagger-default,dagger-random",
                      help=f"comma-separated, of {', '.join(ORDER)}")
  parser.add_argument("--seed", type=int, default=0, help="DAgger's seed, for DAgger rows (default 0)")
  parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/appearance"))
  parser.add_argument("--measurements", type=pathlib.Path, default=MEASUREMENTS)
  parser.add_argument("--write-only", action="store_true",
                      help="write docs/research/results.md from the measurement file")
  parser.add_argument("--no-write", action="store_true", help="do not write docs/research/results.md")
  args = parser.parse_args()
  study = load(args.measurements)
  names = rows_named(args.models, args.write_only)
  if args.seed and not all(ROWS[n].kind == "dagger" for n in names):
    raise SystemExit("--seed is for DAgger rows (dagger-*, recurrent-*dagger-*) only")
  command = (f"python -m research.appearance_study --samples {args.samples} --epochs {args.epochs} --flights "
             f"{args.flights} --val-flights {args.val_flights} --workers {args.workers} --models {args.models}"
             + (f" --seed {args.seed}" if args.seed else ""))
  if names:
    args.out.mkdir(parents=True, exist_ok=True)
  for name in names:
    model, train_s = trained(args, name)
    samples = study_common.card_samples(model) if name in SHIPPED else args.samples  # a shipped model: its card's
    row_key = key(name, args.samples, args.seed)
    evals = args.out / "evals" / folder(row_key)
    preset = lens(name)  # the camera it trained with
    evals.mkdir(parents=True, exist_ok=True)
    study["rows"][row_key] = {
        "test": {look: outcomes(model, look, args.flights, "test", args.workers, evals, preset=preset)
                 for look in LOOKS},
        "validation": outcomes(model, "default", args.val_flights, "validation", args.workers, evals,
                               preset=preset),
        "train_s": train_s, "samples": samples, "flights": args.flights, "val_flights": args.val_flights,
        "measured": str(datetime.date.today()), "command": command,
        "machine": f"{platform.machine()}, {os.cpu_count()} cores", **({"seed": args.seed} if args.seed else {})}
    study_common.save(args.measurements, study)
    print(row_key, json.dumps(study["rows"][row_key]), flush=True)
  if not args.no_write:
    docs.write_section("appearance", section(study), docs.RESULTS)


def section(study: dict) -> str:
  """Section `appearance` of docs/research/results.md from the measurement file's rows."""
  begin, end = docs.markers("appearance")
  model = lambda k: k.split("@")[0].split("+")[0]  # noqa: E731
  seed = lambda k: study["rows"][k].get("seed", 0)  # noqa: E731
  shown = lambda k: model(k) + (f" (seed {seed(k)})" if seed(k) else "")  # noqa: E731

  def label(k: str) -> str:
    sized = "" if k.split("+")[0] == model(k) else f" at {study['rows'][k]['samples']:,} samples"
    return f"`{model(k)}`{sized}" + (f" (DAgger seed {seed(k)})" if seed(k) else "")

  rows = {k: study["rows"][k] for k in sorted(study["rows"], key=lambda k: (ORDER.index(model(k)),
                                                                            study["rows"][k]["samples"], seed(k)))}
  first = next(iter(rows.values()))
  flights, val_flights = first["flights"], first["val_flights"]
  default = next((k for k in SHIPPED if k in rows), None)  # the default model's row, or the thesis network's
  shipped = rows[default]["validation"]["landed_on_platform"] if default else None
  lines = [begin, "## Room looks: pilots trained in the grey room and on random looks", "",
           study_common.measured_by(rows.values())
           + f". The same {flights} test rooms (seed 0) under each look (landed on the platform / crashed); "
           "`heldout` looks are never drawn in training. "
           "`bc-*`: the thesis network by behaviour cloning (target set) on the table's number of oracle samples "
           "of default or random looks" + ("" if "bc-default-augment" not in rows else
                                        " (`bc-default-augment`: of default looks, with `train --augment`)")
           + ("; `recurrent-*`: the recurrent pilot (`--arch recurrent`, hidden size 64) by behaviour cloning on "
              "the same samples (`recurrent-dagger-*`: by DAgger"
              + "".join(f"; {words}" for pattern, words in LEGEND if any(fnmatch.fnmatchcase(n, pattern) for n in rows))
              + ")" if any(n.startswith("recurrent-") for n in rows) else "")
           + f"; `dagger-*`: DAgger with that many labelled samples in {DAGGER_ROUNDS} rounds"
           + ("" if "tello-fisheye" not in rows else "; `tello-fisheye`: the shipped model (the recurrent pilot "
              f"by DAgger with the searching oracle, {rows['tello-fisheye']['samples']:,} samples, default looks)")
           + ("" if "tello-fisheye-thesis" not in rows else "; `tello-fisheye-thesis`: the thesis network by DAgger "
              f"({rows['tello-fisheye-thesis']['samples']:,} samples, default looks), shipped before this study "
              "and beside the recurrent pilot since") + ". Validation: "
           f"{val_flights} validation rooms, default look."
           + (" `(seed S)`: the row's recipe again from DAgger seed S (other round-0 rooms, DAgger flights, batches "
              "and augmentation, and initial weights where they are fresh; the same test and validation rooms); "
              "rows without one are seed 0." if any(seed(k) for k in rows) else "")
           + "".join(f" Rows measured on {date} were restored from the table they wrote (to the 0.1% printed)."
                     for date in sorted({r["measured"] for r in rows.values() if r.get("restored")})), "",
           "| model | samples | measured | validation landed | " + " | ".join(f"test, {look}" for look in LOOKS)
           + " | held-out / default landed | training minutes |",
           "|---|---:|---|" + "---:|" * (len(LOOKS) + 3)]
  for name, row in rows.items():
    test = row["test"]
    cells = [f"{100 * test[look]['landed_on_platform']:.1f}% / {100 * test[look]['crashed']:.1f}%" for look in LOOKS]
    minutes = "-" if row["train_s"] is None else f"{row['train_s'] / 60:.0f}{study_common.shared_mark(row)}"
    lines.append(f"| {shown(name)} | {row['samples']:,} | {row['measured']} | "
                 f"{100 * row['validation']['landed_on_platform']:.1f}% | " + " | ".join(cells)
                 + f" | {held_out_ratio(test):.2f} | {minutes} |")
  landed = {n: {look: r["test"][look]["landed_on_platform"] for look in LOOKS} for n, r in rows.items()}
  lines += study_common.shared_note(rows.values())
  lines.append("")
  for name in (k for k in rows if model(k) in (*SHIPPED, "bc-default", "dagger-default")):
    if name in landed:
      d = landed[name]
      lines.append(f"- {label(name)} (default looks only) lands {100 * d['default']:.1f}% in the grey rooms, "
                   f"{100 * d['random']:.1f}% under random looks and {100 * d['heldout']:.1f}% under held-out "
                   f"ones ({d['heldout'] / d['default']:.2f}x; the target is {TARGET:.2f}x).")
  pairs = (("bc-random", "bc-default"), ("dagger-random", "dagger-default"),
           ("bc-default-augment", "bc-default"), ("recurrent-random", "bc-random"),
           ("recurrent-default", "bc-default"), ("recurrent-dagger-random", "dagger-random"),
           ("recurrent-dagger-random-augment", "recurrent-dagger-random"),
           ("recurrent-search-dagger-random-augment", "recurrent-dagger-random-augment"),
           ("recurrent-search-dagger-random-augment", "tello-fisheye"),
           ("recurrent-wide-dagger-random-augment", "recurrent-dagger-random-augment"),
           ("recurrent-tuned-dagger-random-augment", "recurrent-dagger-random-augment"),
           ("recurrent-tuned-dagger-random-augment", "tello-fisheye"),
           ("recurrent-tuned-dagger-mixed-augment", "recurrent-tuned-dagger-random-augment"),
           ("recurrent-tuned-dagger-mixed-augment", "tello-fisheye"),
           ("recurrent-tuned-dagger-random-augment-blur", "recurrent-tuned-dagger-random-augment"),
           ("recurrent-tuned-dagger-random-augment-blur", "tello-fisheye"),
           ("recurrent-continued-dagger-random-augment", "recurrent-tuned-dagger-random-augment"),
           ("recurrent-continued-dagger-random-augment", "tello-fisheye"),
           ("recurrent-tuned-search-dagger-random-augment", "recurrent-tuned-dagger-random-augment"),
           ("recurrent-tuned-search-dagger-random-augment", "tello-fisheye"),
           ("recurrent-tuned-teacher-dagger-random-augment", "recurrent-tuned-dagger-random-augment"),
           ("recurrent-tuned-teacher-dagger-random-augment", "tello-fisheye"),
           ("recurrent-tuned-teacher-bc-random-augment", "recurrent-tuned-teacher-dagger-random-augment"),
           ("recurrent-tuned-teacher-dagger-twins-random-augment", "recurrent-tuned-teacher-dagger-random-augment"),
           ("recurrent-tuned-teacher-dagger-twins-random-augment", "tello-fisheye"),
           ("recurrent-tuned-teacher-bc-twins-consistency-random-augment",
            "recurrent-tuned-teacher-bc-twins-random-augment"),
           ("recurrent-tuned-widened-dagger-random-augment", "recurrent-tuned-dagger-random-augment"),
           ("recurrent-tuned-widened-dagger-random-augment", "tello-fisheye"),
           ("recurrent-tuned-teacher-dagger-twins-random-augment-blur",
            "recurrent-tuned-teacher-dagger-twins-random-augment"),
           ("recurrent-tuned-teacher-dagger-twins-lcn-random-augment",
            "recurrent-tuned-teacher-dagger-twins-random-augment"),
           ("recurrent-tuned-teacher-dagger-twins-lcn-random-augment", "tello-fisheye"),
           ("recurrent-tuned-teacher-dagger-twins-lowpass-random-augment",
            "recurrent-tuned-teacher-dagger-twins-random-augment"),
           ("recurrent-tuned-teacher-dagger-twins-lowpass-random-augment", "tello-fisheye"),
           ("recurrent-tuned-teacher-dagger-twins-exposure-random-augment",
            "recurrent-tuned-teacher-dagger-twins-random-augment"),
           ("recurrent-tuned-teacher-dagger-twins-exposure-random-augment", "tello-fisheye"),
           ("recurrent-tuned-teacher-dagger-twins-exposure-random-augment-blur",
            "recurrent-tuned-teacher-dagger-twins-exposure-random-augment"),
           ("recurrent-tuned-teacher-dagger-twins-exposure-random-augment-blur-looks",
            "recurrent-tuned-teacher-dagger-twins-exposure-random-augment"),
           ("recurrent-tuned-teacher-dagger-twins-exposure-random-augment-blur-looks",
            "recurrent-tuned-teacher-dagger-twins-exposure-random-augment-blur"),
           ("recurrent-tuned-widened-teacher-dagger-twins-exposure-random-augment",
            "recurrent-tuned-teacher-dagger-twins-exposure-random-augment"),
           ("recurrent-tuned-teacher-dagger-twins-exposure-darkfloor-augment",
            "recurrent-tuned-teacher-dagger-twins-exposure-random-augment"),
           ("recurrent-tuned-teacher-dagger-twins-exposure-varied-augment",
            "recurrent-tuned-teacher-dagger-twins-exposure-random-augment"),
           ("recurrent-tuned-teacher-dagger-twins-equalize-random-augment",
            "recurrent-tuned-teacher-dagger-twins-exposure-random-augment"),
           ("recurrent-tuned-teacher-dagger-twins-exposure-heldout-augment",
            "recurrent-tuned-teacher-dagger-twins-exposure-random-augment"),
           ("recurrent-tuned-widened-teacher-dagger-twins-exposure-heldout-augment",
            "recurrent-tuned-teacher-dagger-twins-exposure-heldout-augment"),
           ("recurrent-fisheyetrue-dagger-random-augment", "recurrent-dagger-random-augment"))
  sizes = sorted({r["samples"] for r in rows.values()})
  for (name, base), size in ((pair, size) for pair in pairs for size in sizes):  # at equal samples
    name, base = key(name, size), key(base, size)
    plain, other = landed.get(base), landed.get(name)
    if plain and other and rows[base]["samples"] == rows[name]["samples"]:  # (a shipped row: its card's samples)
      lines.append(f"- {label(name)} against {label(base)}: held-out looks {100 * other['heldout']:.1f}% "
                   f"vs {100 * plain['heldout']:.1f}%, grey rooms {100 * other['default']:.1f}% vs "
                   f"{100 * plain['default']:.1f}%.")
  for m in dict.fromkeys(model(k) for k in rows):  # a model measured at several budgets: what more samples bought
    sized = [k for k in rows if model(k) == m and not seed(k)]
    for small, large in zip(sized, sized[1:]):
      a, b = landed[small], landed[large]
      lines.append(f"- `{m}` from {rows[small]['samples']:,} to {rows[large]['samples']:,} samples: held-out looks "
                   f"{100 * a['heldout']:.1f}% -> {100 * b['heldout']:.1f}%, grey rooms {100 * a['default']:.1f}% -> "
                   f"{100 * b['default']:.1f}%, held-out / default {a['heldout'] / a['default']:.2f}x -> "
                   f"{b['heldout'] / b['default']:.2f}x.")
  for name in (k for k in rows if model(k).endswith("-twins-random-augment")):  # against its flights alone
    alone = key(model(name).replace("-twins-", "-"), rows[name]["samples"] // 2)
    if alone in landed:
      a, b = landed[name], landed[alone]
      what = ("the same flights without their twins" if "-bc-" in name  # one round: the very flights
              else "as many flown samples, without twins (its later rounds flown by other models)")
      lines.append(f"- {label(name)} against {label(alone)}, {what}: held-out looks "
                   f"{100 * a['heldout']:.1f}% vs {100 * b['heldout']:.1f}%, grey rooms {100 * a['default']:.1f}% vs "
                   f"{100 * b['default']:.1f}%, validation {100 * rows[name]['validation']['landed_on_platform']:.1f}% "
                   f"vs {100 * rows[alone]['validation']['landed_on_platform']:.1f}%.")
  for name in (k for k in rows if seed(k)):  # a row again from another seed: how far one run is from another
    seed0, again = landed.get(key(model(name), rows[name]["samples"])), landed[name]
    if seed0:
      lines.append(f"- {label(name)} against DAgger seed 0: held-out looks {100 * again['heldout']:.1f}% vs "
                   f"{100 * seed0['heldout']:.1f}%, grey rooms {100 * again['default']:.1f}% vs "
                   f"{100 * seed0['default']:.1f}%.")
  for name, row in rows.items():
    held = row["test"]["heldout"]
    if ROWS[model(name)].settings.get("arch") == "recurrent" and "landed_outside" in held:
      lines.append(f"- {label(name)} under held-out looks: landed outside the platform "
                   f"{100 * held['landed_outside']:.1f}%, crashed {100 * held['crashed']:.1f}%, "
                   f"did not land {100 * held['did_not_land']:.1f}%.")
  for name in (k for k in rows if recipe(k).ceiling):
    d = landed[name]
    lines.append(f"- Ceiling: {label(name)}, trained on held-out looks, lands {100 * d['heldout']:.1f}% under "
                 f"them and {100 * d['default']:.1f}% in the grey rooms ({d['heldout'] / d['default']:.2f}x).")
  target = {n: r for n, r in landed.items() if model(n) not in (*SHIPPED, "bc-default", "dagger-default")
            and not recipe(n).ceiling and r["heldout"] >= TARGET * r["default"]}
  if target:
    lines.append(f"- At or past the {TARGET:.2f}x target: " + "; ".join(
        f"{label(n)} ({r['heldout'] / r['default']:.2f}x: {100 * r['default']:.1f}% in the grey rooms, "
        f"{100 * r['heldout']:.1f}% under held-out looks)" for n, r in target.items()) + ".")
  if shipped is not None:
    other_looks = lambda n: recipe(n).look in RANDOMISED or recipe(n).settings.get("augment")  # noqa: E731
    within = [n for n, r in rows.items() if other_looks(n) and not recipe(n).ceiling and lens(n) == "fisheye"
              and r["validation"]["landed_on_platform"] >= shipped - 0.01]
    randomised = [n for n in rows if trained_on_random_looks(n)]
    best = max(randomised, key=lambda n: rows[n]["validation"]["landed_on_platform"], default=None)
    lines.append("- Shipping (validation rooms, default look): models trained for other looks within one point "
                 f"of the shipped model's ({label(default)}) {100 * shipped:.1f}%: "
                 f"{', '.join(map(label, within)) if within else 'none'}"
                 + ("." if within else ", so the shipped model stays the default.")
                 + ("" if best is None else f" Of those trained on random looks (or half of them), {label(best)} "
                    f"lands most there ({100 * rows[best]['validation']['landed_on_platform']:.1f}%): it ships "
                    "beside the default as tello_mj/models/tello-fisheye-random."))
  lines.append(end)
  return "\n".join(lines)


if __name__ == "__main__":
  main()
