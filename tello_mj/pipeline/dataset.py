"""The HDF5 dataset: schema, a durable flight-at-a-time writer, and a streaming reader.

Layout (schema version 3):
  images         (N, H, W) uint8   grey camera frames, chunked and compressed
  sensors        (N, 3)    float32 height (m), distance from takeoff (m), commands since takeoff
  prev_commands  (N, 2)    int8    the two previous commands, most recent first; -1 = none
  labels         (N,)      int8    the optimal next command (0 takeoff .. 4 ccw)
  optimal        (N,)      uint8   every command that starts an optimal path, bit a for command a
  flight         (N,)      int32   index of the flight the sample belongs to
  flights        (F,)      compound: FLIGHT_FIELDS, one row per flight: its `index` (unique in the
                           file), its room, its samples, its DAgger `round` (0 for collect) and
                           `twin_of`: the index of the flight whose grey twin it is (-1: none)
  attrs: schema_version, config (JSON of everything that made the file), n_samples, n_flights

`n_samples`/`n_flights` are written after a flight's rows and flushed with them: a reader trusts
them, not the dataset lengths, so a writer killed mid-flight leaves whole flights only.
Older files are still read: version 2 (a DAgger flight's round and twin only in its index, as
r * 10,000,000 + k, twins + 5,000,000) with the columns filled from it; version 1 (no `optimal`)
with the mask of the single label as well.
"""

import json
import pathlib

import h5py
import numpy as np

SCHEMA_VERSION = 3
READABLE_VERSIONS = (1, 2, 3)
FLIGHT_FIELDS = [("index", "<i8"), ("seed", "<i8"), ("redraws", "<i4"), ("n_obstacles", "<i2"),
                 ("obstacle_volume", "<f4"), ("start_distance", "<f4"), ("bfs_length", "<i2"),
                 ("first_sample", "<i8"), ("n_samples", "<i4"), ("round", "<i4"), ("twin_of", "<i8")]
FLIGHT_DTYPE = np.dtype(FLIGHT_FIELDS)
FLIGHT_DEFAULTS = {"twin_of": -1}  # a record's fields it leaves out: 0, or this
ROUND_STRIDE = 10_000_000  # DAgger's flight index, unique in its file: round r's flight k at r * ROUND_STRIDE + k,
TWIN_OFFSET = ROUND_STRIDE // 2  # its grey twin at + TWIN_OFFSET (version 2 files said round and twin only so)
TABLE_CHUNK = 1024  # rows per chunk of the small uncompressed columns
# Images: deflate at level 1. Deterministic (h5py's lzf leaves its hash table uninitialised, so the
# same pixels could compress to other bytes), smaller than lzf and about as fast (docs/decisions.md).
IMAGE_COMPRESSION = ("gzip", 1)
SPLITS = {"train": 0.70, "val": 0.15, "test": 0.15}
SPLIT_SEED = 20200901  # fixed: the same file always splits the same way


class DatasetError(ValueError):
  """A dataset file that cannot be used: missing, truncated, another schema or other settings."""


class DatasetWriteError(DatasetError):
  """A flight could not be written (e.g. the disk is full); the file holds the flights before it."""


def _no_space(error: BaseException) -> bool:
  text = str(error)
  return getattr(error, "errno", None) == 28 or "errno = 28" in text or "No space left" in text


def _columns(height: int, width: int, version: int = SCHEMA_VERSION) -> dict:
  columns = {"images": ((height, width), np.uint8), "sensors": ((3,), np.float32),
             "prev_commands": ((2,), np.int8), "labels": ((), np.int8), "flight": ((), np.int32)}
  if version >= 2:
    columns["optimal"] = ((), np.uint8)
  return columns


def compression_name(compression: tuple = IMAGE_COMPRESSION) -> str:
  """A filter as prose: "lzf", "gzip level 1"."""
  name, level = compression
  return name if level is None else f"{name} level {level}"


def single_label_mask(labels) -> np.ndarray:
  """The optimal-set mask holding just each sample's label."""
  return np.left_shift(1, np.asarray(labels, np.int64)).astype(np.uint8)


def _open(path: pathlib.Path, mode: str, **options) -> h5py.File:
  try:
    return h5py.File(path, mode, **options)
  except FileNotFoundError:
    raise DatasetError(f"{path}: no such dataset file") from None
  except OSError as e:
    raise DatasetError(f"{path} is truncated or not an HDF5 file ({str(e).splitlines()[0]}); "
                       "collect it again into a new file") from None


def _check(f: h5py.File, path) -> None:
  version = f.attrs.get("schema_version")
  if version not in READABLE_VERSIONS:
    raise DatasetError(f"{path} has schema version {version}; this tello-mj reads versions "
                       f"{', '.join(map(str, READABLE_VERSIONS))}: collect it again with this version")
  columns = _columns(1, 1, int(version))
  missing = [k for k in (*columns, "flights") if k not in f]
  if missing or "n_samples" not in f.attrs:
    raise DatasetError(f"{path} lacks {', '.join(missing) or 'n_samples'}; collect it again")
  names = f["flights"].dtype.names or ()
  wrong = [k for k in (*columns, "flights") if not isinstance(f[k], h5py.Dataset)]
  if wrong or any(name not in names for name in ("first_sample", "n_samples")):
    raise DatasetError(f"{path} has no usable {', '.join(wrong) or 'flights table'} (another layout than "
                       "tello-mj writes); collect it again")
  n = int(f.attrs["n_samples"])
  if any(f[k].shape[0] < n for k in columns) or f["flights"].shape[0] < f.attrs["n_flights"]:
    raise DatasetError(f"{path} is truncated (fewer rows than its n_samples); collect it again")
  _config(f, path)


def _config(f: h5py.File, path) -> dict:
  """The file's config attribute, parsed; DatasetError naming the file when it is not a JSON object."""
  try:
    config = json.loads(f.attrs.get("config", ""))
  except (json.JSONDecodeError, TypeError) as e:
    raise DatasetError(f"{path}: its config attribute is not JSON ({e}); collect it again") from None
  if not isinstance(config, dict):
    raise DatasetError(f"{path}: its config attribute is not a JSON object; collect it again")
  return config


def inspect(path: pathlib.Path) -> dict:
  """Opens `path` read-only, checks it, returns its attrs as a dict (config parsed)."""
  with _open(path, "r") as f:
    _check(f, path)
    return {"config": _config(f, path), "n_samples": int(f.attrs["n_samples"]),
            "n_flights": int(f.attrs["n_flights"]), "image_shape": f["images"].shape[1:],
            "schema_version": int(f.attrs["schema_version"])}


class DatasetWriter:
  """Appends whole flights to a new or partly written dataset; a context manager.

  Args:
    path: the .h5 file. When it exists it must hold the same `config`: writing resumes after its
      last whole flight (rows past `n_samples` from an interrupted write are cut off).
    config: JSON-able description of how the data was made, stored in attrs["config"].
    image_shape: (H, W).
    compression: the images' h5py filter and its options, e.g. ("gzip", 1) or ("lzf", None); a
      resumed file keeps the filter it was written with.
    target: a config key that may differ from the file's (the sample budget): the file grows, and
      a larger value replaces the stored one.
  """

  def __init__(self, path: pathlib.Path, config: dict, image_shape: tuple[int, int],
               compression: tuple = IMAGE_COMPRESSION, target: str | None = None):
    self.path = pathlib.Path(path)
    text = json.dumps(config, sort_keys=True)
    if self.path.exists():
      found = inspect(self.path)  # read-only first: a bad file is left untouched

      def settings(c):
        return json.dumps({k: v for k, v in c.items() if k != target}, sort_keys=True)

      if settings(found["config"]) != settings(config):
        raise DatasetError(f"{self.path} was collected with other settings; use another --out, "
                           "or the same options to resume or grow it")
      if found["schema_version"] != SCHEMA_VERSION:
        raise DatasetError(f"{self.path} has schema version {found['schema_version']}; this tello-mj "
                           f"writes version {SCHEMA_VERSION} and reads the old file as it is: "
                           "collect more into a new --out")
      self._file = _open(self.path, "r+", rdcc_nbytes=0)
      if target is not None and config.get(target, 0) > found["config"].get(target, 0):
        self._file.attrs["config"] = text  # grown: the larger budget is the file's now
      self.n_samples, self.n_flights = found["n_samples"], found["n_flights"]
      for name in _columns(1, 1):
        self._file[name].resize(self.n_samples, axis=0)
      self._file["flights"].resize(self.n_flights, axis=0)
    else:
      # Crash safety (a writer killed mid-flight must leave the last committed state readable):
      # - the default (earliest) format, so no file-consistency flag stays set after a kill;
      # - no reuse of freed file space, so data and metadata the last flush points to survive;
      # - one compressed chunk per image, so a committed chunk is never rewritten; the small columns
      #   are uncompressed, so their shared chunks are updated in place.
      # - no chunk cache (rdcc_nbytes=0), so a chunk is written, and a full disk reported, by the
      #   write that makes it, not later from a cache eviction where errors cannot be raised.
      self._file = h5py.File(self.path, "w", fs_strategy="none", rdcc_nbytes=0)
      for name, (shape, dtype) in _columns(*image_shape).items():
        image = name == "images"
        self._file.create_dataset(name, shape=(0, *shape), maxshape=(None, *shape), dtype=dtype,
                                  chunks=(1 if image else TABLE_CHUNK, *shape),
                                  compression=compression[0] if image else None,
                                  compression_opts=compression[1] if image else None)
      self._file.create_dataset("flights", shape=(0,), maxshape=(None,), dtype=FLIGHT_DTYPE,
                                chunks=(256,))
      self._file.attrs["schema_version"] = SCHEMA_VERSION
      self._file.attrs["config"] = text
      self._commit(0, 0)

  def _commit(self, n_samples: int, n_flights: int) -> None:
    """Makes the first `n_samples` rows and `n_flights` flights the file's, on disk; the writer's
    counts follow only once that has succeeded."""
    self._file.attrs["n_samples"] = n_samples
    self._file.attrs["n_flights"] = n_flights
    self._file.flush()
    self.n_samples, self.n_flights = n_samples, n_flights

  def append(self, flight) -> None:
    """Writes a made flight (tello_mj.pipeline.collect.Flight: its record, images, sensors,
    prev_commands, labels and optimal masks), then its twin where it has one, as `append_flight`."""
    for one in (flight,) if flight.twin is None else (flight, flight.twin):
      self.append_flight(one.record, one.images, one.sensors, one.prev_commands, one.labels, one.optimal)

  def append_flight(self, record: dict, images, sensors, prev_commands, labels, optimal=None) -> None:
    """Writes one flight (its rows and its table entry) and flushes; then commits the new sample
    count and flushes again. `optimal` (5-bit masks) defaults to each label alone.

    A write that fails (a full disk) raises DatasetWriteError and leaves the file at its last
    committed flight: the count is committed only after the flight's data is on disk. The writer
    is closed then; rerun to resume.
    """
    if self._file is None:
      raise DatasetWriteError(f"{self.path}: the writer is closed after a failed write")
    try:
      self._write_flight(record, images, sensors, prev_commands, labels, optimal)
    except (OSError, RuntimeError) as e:
      self._abandon()
      flights = f"flights 0..{self.n_flights - 1}" if self.n_flights else "no flights"
      what = "no space left on device" if _no_space(e) else f"a write failed ({str(e).splitlines()[0]})"
      raise DatasetWriteError(f"{what} while writing flight {self.n_flights} to {self.path}; the file "
                              f"holds {flights} ({self.n_samples:,} samples); free space and rerun "
                              "the same command to resume") from None

  def _abandon(self) -> None:
    """Closes the file after a failed write without writing anything more (errors are ignored:
    what is on disk up to the last commit is what counts)."""
    file, self._file = self._file, None
    try:
      file.close()
    except Exception:  # noqa: BLE001 - the disk may still be full
      pass

  def _write_flight(self, record, images, sensors, prev_commands, labels, optimal) -> None:
    n = len(labels)
    start = self.n_samples
    if optimal is None:
      optimal = single_label_mask(labels)
    columns = {"images": images, "sensors": sensors, "prev_commands": prev_commands,
               "labels": labels, "optimal": optimal, "flight": np.full(n, record["index"], np.int32)}
    for name, values in columns.items():
      ds = self._file[name]
      ds.resize(start + n, axis=0)
      ds[start:start + n] = values
    row = np.zeros(1, FLIGHT_DTYPE)
    for key in FLIGHT_DTYPE.names:
      row[key] = record.get(key, FLIGHT_DEFAULTS.get(key, 0))
    row["first_sample"], row["n_samples"] = start, n
    flights = self._file["flights"]
    flights.resize(self.n_flights + 1, axis=0)
    flights[self.n_flights] = row[0]
    self._file.flush()  # the flight's data, before the count that makes it part of the file
    self._commit(start + n, self.n_flights + 1)

  def truncate(self, n_flights: int) -> None:
    """Keeps the first `n_flights` flights and their samples (resuming a job at a boundary)."""
    if not 0 <= n_flights <= self.n_flights:
      raise ValueError(f"n_flights must be in 0..{self.n_flights}, got {n_flights}")
    if n_flights == self.n_flights:
      return
    n_samples = int(self._file["flights"][n_flights]["first_sample"])
    for name in _columns(1, 1):
      self._file[name].resize(n_samples, axis=0)
    self._file["flights"].resize(n_flights, axis=0)
    self._commit(n_samples, n_flights)

  def close(self) -> None:
    if self._file is not None:
      self._file.close()
      self._file = None

  def __enter__(self) -> "DatasetWriter":
    return self

  def __exit__(self, *exc) -> None:
    self.close()


def _flights_table(found: np.ndarray) -> np.ndarray:
  """A file's flights table in FLIGHT_DTYPE: version 2's `round` and `twin_of` read from its index."""
  if found.dtype == FLIGHT_DTYPE:
    return found
  table = np.zeros(len(found), FLIGHT_DTYPE)
  for name in found.dtype.names:
    if name in FLIGHT_DTYPE.names:
      table[name] = found[name]
  round_index, k = np.divmod(found["index"], ROUND_STRIDE)
  table["round"] = round_index
  table["twin_of"] = np.where(k >= TWIN_OFFSET, found["index"] - TWIN_OFFSET, -1)
  return table


class Dataset:
  """Read-only view of a dataset file that streams batches from disk; a context manager.

  Splits are by flight (a flight's samples never straddle splits): the file's flights are permuted
  with a fixed seed and cut 70/15/15, so the same file always gives the same splits.
  """

  def __init__(self, path: pathlib.Path):
    self.path = pathlib.Path(path)
    self._file = _open(self.path, "r")
    try:
      _check(self._file, self.path)
    except DatasetError:
      self._file.close()
      raise
    self.n_samples = int(self._file.attrs["n_samples"])
    self.schema_version = int(self._file.attrs["schema_version"])
    self.config = _config(self._file, self.path)
    self.flights = _flights_table(self._file["flights"][: int(self._file.attrs["n_flights"])])
    self.image_shape = tuple(self._file["images"].shape[1:])

  @property
  def appearance(self) -> str:
    """The looks its rooms were drawn with (collect's config, or a DAgger run's; "default" in files
    written before looks existed)."""
    return self.config.get("appearance", self.config.get("dagger", {}).get("appearance", "default"))

  def labels(self) -> np.ndarray:
    """(n_samples,) int8 labels of the whole file (1 byte a sample: fits in memory)."""
    return self._file["labels"][: self.n_samples]

  def split_flights(self, split: str) -> np.ndarray:
    """Rows of `self.flights` in `split` ("train", "val" or "test"), in file order."""
    if split not in SPLITS:
      raise ValueError(f"split must be one of {', '.join(SPLITS)}, got {split!r}")
    n = len(self.flights)
    order = np.random.default_rng(SPLIT_SEED).permutation(n)
    n_train, n_val = round(SPLITS["train"] * n), round(SPLITS["val"] * n)
    part = {"train": order[:n_train], "val": order[n_train:n_train + n_val],
            "test": order[n_train + n_val:]}[split]
    return np.sort(part)

  def split_indices(self, split: str) -> np.ndarray:
    """Sample indices (int64, ascending) of `split`."""
    rows = self.flights[self.split_flights(split)]
    if not len(rows):
      return np.zeros(0, np.int64)
    return np.concatenate([np.arange(r["first_sample"], r["first_sample"] + r["n_samples"])
                           for r in rows]).astype(np.int64)

  def read(self, indices: np.ndarray) -> dict:
    """Rows at ascending `indices`, read as one contiguous slice: {column: array}."""
    lo, hi = int(indices[0]), int(indices[-1]) + 1
    local = indices - lo
    rows = {name: self._file[name][lo:hi][local] for name in _columns(1, 1, self.schema_version)}
    if "optimal" not in rows:  # version 1
      rows["optimal"] = single_label_mask(rows["labels"])
    return rows

  def batches(self, split: str, batch_size: int, rng: np.random.Generator | None = None,
              block: int = 2048):
    """Yields dicts of `batch_size` rows (the last batch may be smaller) of `split`.

    Memory stays within one block of `block` samples. With `rng`, blocks come in random order and
    samples are shuffled within each block; without, file order.
    """
    if batch_size <= 0:
      raise ValueError(f"batch_size must be positive, got {batch_size}")
    indices = self.split_indices(split)
    blocks = [indices[i:i + block] for i in range(0, len(indices), block)]
    order = rng.permutation(len(blocks)) if rng is not None else range(len(blocks))
    carry = None
    for b in order:
      rows = self.read(blocks[b])
      if rng is not None:
        perm = rng.permutation(len(blocks[b]))
        rows = {k: v[perm] for k, v in rows.items()}
      if carry is not None:
        rows = {k: np.concatenate([carry[k], v]) for k, v in rows.items()}
      n_full = len(rows["labels"]) // batch_size * batch_size
      for i in range(0, n_full, batch_size):
        yield {k: v[i:i + batch_size] for k, v in rows.items()}
      carry = {k: v[n_full:] for k, v in rows.items()} if n_full < len(rows["labels"]) else None
    if carry is not None:
      yield carry

  def close(self) -> None:
    self._file.close()

  def __enter__(self) -> "Dataset":
    return self

  def __exit__(self, *exc) -> None:
    self.close()
