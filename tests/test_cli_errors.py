"""Every bad input a user was seen to give ends in one line naming what to fix, exit 2, no
traceback, and no file written or changed (digests of the folder before and after)."""

import hashlib
import io
import json
import pathlib
import shutil
import zipfile

import h5py
import numpy as np
import pytest

from tello_mj import cli
from tello_mj.models import SHIPPED_MODEL


def _damaged_model(d: pathlib.Path) -> None:
  shutil.copytree(SHIPPED_MODEL, d / "m")
  data = (d / "m" / "model.npz").read_bytes()
  (d / "m" / "model.npz").write_bytes(data[: len(data) // 2])  # truncated


def _card(value):
  def make(d: pathlib.Path) -> None:
    shutil.copytree(SHIPPED_MODEL, d / "m")
    (d / "m" / "model.json").write_text(json.dumps(value))
  return make


def _fake_data(d: pathlib.Path) -> None:
  from test_train import _fake_data as fake
  fake(d / "d.h5")


def _bad_crc_checkpoint(d: pathlib.Path) -> None:
  _fake_data(d)
  (d / "run").mkdir()
  buffer = io.BytesIO()
  np.savez(buffer, w=np.arange(1000, dtype=np.float32), meta=np.frombuffer(b'{"version": 1}', np.uint8))
  data = bytearray(buffer.getvalue())
  with zipfile.ZipFile(io.BytesIO(bytes(data))) as z:
    offset = z.getinfo("w.npy").header_offset + 200  # inside the array's bytes
  data[offset] ^= 0xFF
  (d / "run" / "checkpoint.npz").write_bytes(bytes(data))


def _wrong_flights_dtype(d: pathlib.Path) -> None:
  with h5py.File(d / "d.h5", "w") as f:
    for name, shape, dtype in (("images", (0, 120, 160), np.uint8), ("sensors", (0, 3), np.float32),
                               ("prev_commands", (0, 2), np.int8), ("labels", (0,), np.int8),
                               ("optimal", (0,), np.uint8), ("flight", (0,), np.int32)):
      f.create_dataset(name, shape=shape, dtype=dtype)
    f.create_dataset("flights", data=np.zeros(3, np.int64))
    f.attrs.update({"schema_version": 2, "n_samples": 0, "n_flights": 0, "config": "{}"})


def _config_not_json(d: pathlib.Path) -> None:
  _fake_data(d)
  with h5py.File(d / "d.h5", "r+") as f:
    f.attrs["config"] = "{not json"


def _dagger_state(text: str):
  def make(d: pathlib.Path) -> None:
    (d / "dg").mkdir()
    (d / "dg" / "dagger.json").write_text(text)
  return make


def _data_and_config(text: str):
  """A dataset and a --config file {d}/c.json (or .toml) holding `text`."""
  def make(d: pathlib.Path) -> None:
    _fake_data(d)
    (d / ("c.toml" if text.startswith("toml:") else "c.json")).write_text(text.removeprefix("toml:"))
  return make


def _nothing(d: pathlib.Path) -> None:
  (d / "dir").mkdir()


CASES = [  # (name, set-up, arguments ({d}: the folder), what the line must say)
    ("seed too large", _nothing, "collect --samples 10 --seed 9223372036854775808 --out {d}/s.h5",
     "--seed: must be in 0..9,223,372,036,854,775,807"),
    ("seed too large, eval", _nothing, "eval --policy oracle --flights 1 --seed 9223372036854775808 --out {d}/r",
     "--seed"),
    ("truncated model.npz, eval", _damaged_model, "eval --model {d}/m --flights 1 --out {d}/r", "damaged"),
    ("truncated model.npz, fly", _damaged_model, "fly --model {d}/m --out {d}/f.mp4", "damaged"),
    ("model.json a list", _card([1, 2]), "eval --model {d}/m --flights 1 --out {d}/r", "not a model card"),
    ("model.json camera a number", _card({"version": 1, "camera": 3}), "eval --model {d}/m --flights 1 --out {d}/r",
     "not a model card"),
    ("checkpoint with a bad CRC", _bad_crc_checkpoint, "train --data {d}/d.h5 --out {d}/run --resume", "damaged"),
    ("flights of another dtype", _wrong_flights_dtype, "train --data {d}/d.h5 --out {d}/run", "flights table"),
    ("config attribute not JSON", _config_not_json, "train --data {d}/d.h5 --out {d}/run",
     "config attribute is not JSON"),
    ("cache inf", _fake_data, "train --data {d}/d.h5 --out {d}/run --cache-gb inf", "--cache-gb"),
    ("cache nan", _fake_data, "train --data {d}/d.h5 --out {d}/run --cache-gb nan", "--cache-gb"),
    ("cache negative", _fake_data, "train --data {d}/d.h5 --out {d}/run --cache-gb -1", "--cache-gb"),
    ("step size zero", _data_and_config('{"lr": 0}'), "train --data {d}/d.h5 --out {d}/run --config {d}/c.json",
     "lr must be positive"),
    ("step size not a number", _data_and_config('{"lr": "fast"}'),
     "train --data {d}/d.h5 --out {d}/run --config {d}/c.json", "field 'lr' must be float"),
    ("weight decay negative", _data_and_config("toml:l2 = -1.0"),
     "train --data {d}/d.h5 --out {d}/run --config {d}/c.toml", "l2 non-negative"),
    ("unknown config field", _data_and_config('{"hiden": 8}'),
     "train --data {d}/d.h5 --out {d}/run --config {d}/c.json", "unknown field 'hiden' of TrainConfig"),
    ("config not JSON", _data_and_config('{"hidden": '), "train --data {d}/d.h5 --out {d}/run --config {d}/c.json",
     "not valid JSON"),
    ("config not an object", _data_and_config('[8]'), "train --data {d}/d.h5 --out {d}/run --config {d}/c.json",
     "expected an object of config fields"),
    ("config file missing", _nothing, "dagger --out {d}/dg --config {d}/none.json", "--config"),
    ("dagger config of the wrong type", _data_and_config('{"rounds": "two", "samples_per_round": 10}'),
     "dagger --out {d}/dg --config {d}/c.json", "field 'rounds' must be int"),
    ("dagger without rounds", _nothing, "dagger --samples-per-round 10 --out {d}/dg", "--rounds"),
    ("batch larger than the split", _fake_data, "train --data {d}/d.h5 --out {d}/run --batch 1000000000",
     "is larger than the train split"),
    ("local port too large", _nothing,
     "fly --real --tello-ip 127.0.0.1 --local-port 99999 --model {d}/m", "--local-port"),
    ("dagger.json without config", _dagger_state('{"rounds": []}'),
     "dagger --rounds 1 --samples-per-round 10 --out {d}/dg", "not a DAgger state file"),
    ("dagger.json not JSON", _dagger_state("nope"), "dagger --rounds 1 --samples-per-round 10 --out {d}/dg",
     "dagger.json is not JSON"),
    ("collect into a directory", _nothing, "collect --samples 10 --out {d}/dir", "is a directory"),
    ("absurd sample count", _nothing, "collect --samples 100000000000000000000000 --out {d}/s.h5", "--samples"),
    ("goal radius wider than the platform", _nothing, "collect --samples 10 --goal-radius 0.4 --out {d}/s.h5",
     "--goal-radius"),
    ("absurd fps", _nothing, "fly --policy oracle --fps 100000000000000 --out {d}/f.mp4", "--fps"),
    ("record where nothing can be written", _nothing, "serve --record /proc/x/v.mp4", "--record"),
    ("host that is not an address", _nothing, "serve --host 127.0.0.999 --port 9897", "--host 127.0.0.999"),
]


def _digests(folder: pathlib.Path) -> dict:
  return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
          for p in sorted(folder.rglob("*"))}


@pytest.mark.parametrize("name, setup, argv, message", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_exit_2_and_touches_nothing(tmp_path, capsys, name, setup, argv, message):
  setup(tmp_path)
  before = _digests(tmp_path)
  capsys.readouterr()
  assert cli.main(argv.format(d=tmp_path).split()) == 2
  err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
  assert len(err) == 1 and "Traceback" not in err[0], err
  assert message in err[0], err[0]
  assert _digests(tmp_path) == before
