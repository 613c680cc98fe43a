"""The recurrent pilot's set accuracy on the drawn looks and on the grey twins of a dagger --twins
dataset, apart: train_jax.sequences.evaluate, training's history and metrics, the CLI's summary."""

import json

import jax
import numpy as np
import pytest
from conftest import config_file
from test_consistency import _twins_file, _without_twins

from tello_mj import cli
from tello_mj.pipeline import dataset, report
from train_jax import recurrent, sequences, train


def _set_accuracy(params, flights: list[dict]) -> tuple[float, int]:
  """Set accuracy of `params` over `flights` scored on their own, and their steps."""
  return (sequences.evaluate(params, sequences.FlightBatches(flights, 3))["set_accuracy"],
          sum(len(f["labels"]) for f in flights))


def test_evaluate_scores_drawn_looks_and_grey_twins_apart(tmp_path):
  data = _twins_file(tmp_path / "twins.h5", n_flights=10)
  params = recurrent.init(jax.random.PRNGKey(1), recurrent.RecurrentArchitecture(hidden=8))
  with dataset.Dataset(data) as d:
    flights = sequences.FlightBatches.read(d, "train", 3)  # a short last batch too
    twin_of = d.flights["twin_of"][d.split_flights("train")]
  np.testing.assert_array_equal(flights.grey, twin_of >= 0)
  scores = sequences.evaluate(params, flights)
  looks, n_looks = _set_accuracy(params, [f for f, g in zip(flights.flights, flights.grey) if not g])
  grey, n_grey = _set_accuracy(params, [f for f, g in zip(flights.flights, flights.grey) if g])
  assert n_looks and n_grey
  assert scores["set_accuracy_looks"] == pytest.approx(looks)
  assert scores["set_accuracy_grey_twins"] == pytest.approx(grey)
  assert scores["set_accuracy"] == pytest.approx((looks * n_looks + grey * n_grey) / (n_looks + n_grey))
  assert report.by_look(scores) == f" (drawn looks {100 * looks:.1f}%, grey twins {100 * grey:.1f}%)"
  # Flights of one kind, or of none known, score as one.
  for alone in (sequences.FlightBatches(flights.flights, 3),
                sequences.FlightBatches(flights.flights, 3, grey=np.zeros(len(flights.flights), bool))):
    assert not {"set_accuracy_looks", "set_accuracy_grey_twins"} & set(sequences.evaluate(params, alone))
  assert report.by_look({"set_accuracy": 0.5}) == ""
  with pytest.raises(ValueError, match="grey must be 14 bools, one a flight"):
    sequences.FlightBatches(flights.flights, 3, grey=flights.grey[:3])


def test_training_on_twins_records_both_and_the_cli_prints_them(tmp_path, capsys):
  data = _twins_file(tmp_path / "twins.h5", n_flights=10)
  capsys.readouterr()
  assert cli.main(["train", "--data", str(data), "--out", str(tmp_path / "run"), "--arch", "recurrent",
                   "--config", config_file(tmp_path / "c.json", hidden=8, batch=4), "--epochs", "1"]) == 0
  (epoch,) = json.loads((tmp_path / "run" / "history.json").read_text())
  test = json.loads((tmp_path / "run" / "metrics.json").read_text())
  for scores in ({k.removeprefix("val_"): v for k, v in epoch.items()}, test):
    assert 0 <= scores["set_accuracy_looks"] <= 1 and 0 <= scores["set_accuracy_grey_twins"] <= 1
  assert report.by_look(test) in capsys.readouterr().out
  alone = _without_twins(data, tmp_path / "alone.h5")
  train.fit(train.TrainConfig(epochs=1, patience=1, arch="recurrent", hidden=8, batch=4), alone, tmp_path / "alone")
  assert "set_accuracy_looks" not in json.loads((tmp_path / "alone" / "metrics.json").read_text())
