"""The HDF5 dataset: splits by flight, streaming batches, shuffling with an injected rng, and the
same bytes for the same flights."""

import h5py
import numpy as np
import pytest

from tello_mj.pipeline import dataset


def _fake(path, n_flights=40, seed=0):
  rng = np.random.default_rng(seed)
  with dataset.DatasetWriter(path, {"fake": True}, (4, 5)) as w:
    for i in range(n_flights):
      n = int(rng.integers(5, 30))
      w.append_flight({"index": i, "bfs_length": n}, np.full((n, 4, 5), i % 256, np.uint8),
                      np.zeros((n, 3), np.float32), np.full((n, 2), -1, np.int8),
                      rng.integers(0, 5, n).astype(np.int8))
  return path


def test_splits_are_by_flight_disjoint_and_70_15_15(tmp_path):
  with dataset.Dataset(_fake(tmp_path / "f.h5")) as data:
    parts = {s: data.split_flights(s) for s in dataset.SPLITS}
    assert [len(parts[s]) for s in ("train", "val", "test")] == [28, 6, 6]
    assert sorted(np.concatenate(list(parts.values())).tolist()) == list(range(40))
    seen = {}
    for s in dataset.SPLITS:
      for batch in data.batches(s, 7):
        for f in np.unique(batch["flight"]):
          assert seen.setdefault(int(f), s) == s  # a flight never straddles splits
      assert sum(data.flights[parts[s]]["n_samples"]) == len(data.split_indices(s))
  with dataset.Dataset(tmp_path / "f.h5") as again:
    assert np.array_equal(again.split_flights("val"), parts["val"])  # deterministic


def test_batches_stream_every_sample_once_and_shuffle_by_rng(tmp_path):
  with dataset.Dataset(_fake(tmp_path / "f.h5")) as data:
    want = data.split_indices("train")
    plain = list(data.batches("train", 16, block=50))
    assert all(len(b["labels"]) == 16 for b in plain[:-1]) and 0 < len(plain[-1]["labels"]) <= 16
    labels = np.concatenate([b["labels"] for b in plain])
    np.testing.assert_array_equal(labels, data.labels()[want])
    shuffled = [np.concatenate([b["flight"] for b in data.batches("train", 16, np.random.default_rng(s), 50)])
                for s in (1, 1, 2)]
    np.testing.assert_array_equal(shuffled[0], shuffled[1])
    assert not np.array_equal(shuffled[0], shuffled[2])
    assert sorted(shuffled[0].tolist()) == sorted(np.concatenate([b["flight"] for b in plain]).tolist())
    # Images match their flight through the shuffle.
    for b in data.batches("val", 8, np.random.default_rng(3), 20):
      np.testing.assert_array_equal(b["images"][:, 0, 0], b["flight"] % 256)
    with pytest.raises(ValueError, match="batch_size"):
      next(data.batches("train", 0))


def test_missing_file_is_a_dataset_error(tmp_path):
  with pytest.raises(dataset.DatasetError, match="no such dataset"):
    dataset.Dataset(tmp_path / "none.h5")


def test_optimal_masks_default_to_the_label_and_version_1_files_still_read(tmp_path):
  path = _fake(tmp_path / "f.h5")
  with dataset.Dataset(path) as data:
    assert data.schema_version == dataset.SCHEMA_VERSION == 3
    rows = data.read(np.arange(data.n_samples))
    np.testing.assert_array_equal(rows["optimal"], 1 << rows["labels"].astype(int))
  # The same file as version 1 wrote it: no `optimal` column.
  with h5py.File(path, "r+") as f:
    del f["optimal"]
    f.attrs["schema_version"] = 1
  with dataset.Dataset(path) as old:
    assert old.schema_version == 1
    batch = next(old.batches("train", 8))
    np.testing.assert_array_equal(batch["optimal"], 1 << batch["labels"].astype(int))
  with pytest.raises(dataset.DatasetError, match="schema version 1.*new --out"):
    dataset.DatasetWriter(path, {"fake": True}, (4, 5))
  with h5py.File(path, "r+") as f:
    f.attrs["schema_version"] = 7
  with pytest.raises(dataset.DatasetError, match="schema version 7"):
    dataset.Dataset(path)


def test_a_flights_round_and_twin_are_columns_and_version_2_files_read_them_from_the_index(tmp_path):
  path = tmp_path / "d.h5"
  index = [0, 1, 10_000_000, 15_000_000, 20_000_003, 25_000_003]  # version 2's numbering of DAgger flights
  with dataset.DatasetWriter(path, {"t": 1}, (4, 5)) as w:
    for k in index:
      w.append_flight({"index": k}, np.zeros((2, 4, 5), np.uint8), np.zeros((2, 3), np.float32),
                      np.full((2, 2), -1, np.int8), np.zeros(2, np.int8))
  with dataset.Dataset(path) as data:
    assert data.flights["round"].tolist() == [0] * 6 and data.flights["twin_of"].tolist() == [-1] * 6
    new = data.flights
  # As version 2 wrote it: no `round` or `twin_of` in the flights table.
  old_dtype = np.dtype([(n, new.dtype[n]) for n in new.dtype.names if n not in ("round", "twin_of")])
  with h5py.File(path, "r+") as f:
    del f["flights"]
    f.create_dataset("flights", data=np.array([tuple(r[n] for n in old_dtype.names) for r in new], old_dtype))
    f.attrs["schema_version"] = 2
  with dataset.Dataset(path) as old:
    assert old.schema_version == 2 and old.flights.dtype == dataset.FLIGHT_DTYPE
    assert old.flights["round"].tolist() == [0, 0, 1, 1, 2, 2]
    assert old.flights["twin_of"].tolist() == [-1, -1, -1, 10_000_000, -1, 20_000_003]
    assert old.flights["first_sample"].tolist() == new["first_sample"].tolist()


def _write(path, flights, **options):
  with dataset.DatasetWriter(path, {"t": 1}, flights[0].images.shape[1:], **options) as w:
    for f in flights:
      w.append(f)
  return path.read_bytes()


def test_the_same_flights_write_the_same_bytes_every_time(tmp_path):
  # Camera frames, not synthetic ones: lzf (the filter before) wrote these flights' first file in a
  # process differently from the next ones, as its hash table starts from leftover memory.
  from tello_mj.pipeline import collect
  with collect.Collector(collect.CollectConfig(samples=100, seed=3, optimal_sets=False)) as maker:
    flights = [maker(i) for i in range(8)]
  files = [_write(tmp_path / f"{k}.h5", flights) for k in range(3)]
  assert files[0] == files[1] == files[2]
  images = np.concatenate([f.images for f in flights])
  with dataset.Dataset(tmp_path / "0.h5") as data:
    np.testing.assert_array_equal(data.read(np.arange(data.n_samples))["images"], images)
  # A file written with lzf before grows with lzf and reads the same pixels.
  _write(tmp_path / "lzf.h5", flights[:5], compression=("lzf", None))
  _write(tmp_path / "lzf.h5", flights[5:])
  with dataset.Dataset(tmp_path / "lzf.h5") as data:
    assert len(data.flights) == 8
    np.testing.assert_array_equal(data.read(np.arange(data.n_samples))["images"], images)
  with h5py.File(tmp_path / "0.h5", "r") as new, h5py.File(tmp_path / "lzf.h5", "r") as old:
    assert (new["images"].compression, new["images"].compression_opts) == dataset.IMAGE_COMPRESSION == ("gzip", 1)
    assert old["images"].compression == "lzf"


def test_append_writes_a_flight_then_its_twin(tmp_path):
  from tello_mj.pipeline import collect
  n = 4
  def made(index, value):
    return collect.Flight({"index": index, "bfs_length": n}, np.full((n, 4, 5), value, np.uint8),
                          np.zeros((n, 3), np.float32), np.full((n, 2), -1, np.int8), np.arange(n, dtype=np.int8))
  twinned = made(0, 10)
  twinned.twin = made(1, 20)
  _write(tmp_path / "t.h5", [twinned, made(2, 30)])
  with dataset.Dataset(tmp_path / "t.h5") as data:
    assert data.flights["index"].tolist() == [0, 1, 2]
    assert data.read(np.arange(data.n_samples))["images"][:, 0, 0].tolist() == [10] * n + [20] * n + [30] * n
