"""Which filter compresses the dataset's images: lzf against deflate (gzip) at level 1, measured in
one run. For each filter: bytes a frame, how fast the writer stores flights and a reader loads them,
whether writing the same flights again gives the same bytes, and end-to-end collection samples/s.

    python -m bench.bench_compression

Flights: the first --flights flights of collections of default and of random looks (made once, in
memory); each filter writes all of them into a new file through `DatasetWriter`, as collection does
(a flight at a time, two flushes a flight), --repeats times in alternating order. Collection:
`collect.run` of --samples single-label samples with one worker, --repeats times a filter,
alternating. Medians. Writes its section into docs/benchmarks.md between `compression` markers.
"""

import argparse
import datetime
import hashlib
import os
import pathlib
import platform
import statistics
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

import h5py  # noqa: E402

from research import docs  # noqa: E402
from tello_mj.pipeline import collect  # noqa: E402
from tello_mj.pipeline.dataset import IMAGE_COMPRESSION, DatasetWriter, compression_name  # noqa: E402

BEGIN, END = docs.markers("compression")
FILTERS = {compression_name(c): c for c in (("lzf", None), ("gzip", 1))}
assert IMAGE_COMPRESSION in FILTERS.values()


def made_flights(appearance: str, n: int) -> list:
  with collect.Collector(collect.CollectConfig(samples=10**6, optimal_sets=False, appearance=appearance)) as maker:
    return [maker(i) for i in range(n)]


def write(flights: list, compression: tuple, path: pathlib.Path) -> float:
  """Seconds to write `flights` into a new file at `path`."""
  t0 = time.perf_counter()
  with DatasetWriter(path, {"bench": 1}, flights[0].images.shape[1:], compression=compression) as writer:
    for f in flights:
      writer.append(f)
  return time.perf_counter() - t0


def read_s(path: pathlib.Path) -> float:
  t0 = time.perf_counter()
  with h5py.File(path, "r") as f:
    f["images"][:]
  return time.perf_counter() - t0


def writer_rows(looks: dict, repeats: int) -> list[str]:
  """Table rows per look and filter."""
  rows = []
  with tempfile.TemporaryDirectory() as tmp:
    for look, flights in looks.items():
      n = sum(len(f) for f in flights)
      seconds = {name: [] for name in FILTERS}
      reads = {name: [] for name in FILTERS}
      digests = {name: set() for name in FILTERS}
      sizes = {}
      for r in range(repeats):
        for name in FILTERS if r % 2 == 0 else list(FILTERS)[::-1]:
          path = pathlib.Path(tmp) / f"{look}-{r}-{name[:4]}.h5"
          seconds[name].append(write(flights, FILTERS[name], path))
          reads[name].append(read_s(path))
          data = path.read_bytes()
          digests[name].add(hashlib.sha256(data).hexdigest())
          sizes[name] = len(data)
          path.unlink()
      for name in FILTERS:
        rows.append(f"| {look} | {name} | {sizes[name] / n:,.0f} | {n / statistics.median(seconds[name]):,.0f} | "
                    f"{n / statistics.median(reads[name]):,.0f} | "
                    f"{'yes' if len(digests[name]) == 1 else f'no ({len(digests[name])} different files)'} |")
        print(rows[-1], flush=True)
  return rows


def collection_rates(samples: int, repeats: int) -> dict:
  rates = {name: [] for name in FILTERS}
  for r in range(repeats):
    for name in FILTERS if r % 2 == 0 else list(FILTERS)[::-1]:
      with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        collect.run(collect.CollectConfig(samples=samples, seed=r, optimal_sets=False),
                    pathlib.Path(tmp) / "d.h5", compression=FILTERS[name])
        rates[name].append(samples / (time.perf_counter() - t0))
  return {name: statistics.median(v) for name, v in rates.items()}


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--flights", type=int, default=150)
  parser.add_argument("--samples", type=int, default=5000)
  parser.add_argument("--repeats", type=int, default=5)
  parser.add_argument("--note", default="", help="a sentence on the conditions (e.g. a shared machine)")
  parser.add_argument("--no-write", action="store_true")
  args = parser.parse_args()
  looks = {look: made_flights(look, args.flights) for look in ("default", "random")}
  rows = writer_rows(looks, args.repeats)
  collected = collection_rates(args.samples, args.repeats)
  lzf, gzip = collected["lzf"], collected["gzip level 1"]
  lines = [
      BEGIN, "## Image compression in the dataset", "",
      f"{datetime.date.today()}, `python -m bench.bench_compression --flights {args.flights} --samples "
      f"{args.samples} --repeats {args.repeats}`, {platform.machine()}, {os.cpu_count()} cores, "
      f"h5py {h5py.__version__} (HDF5 {h5py.version.hdf5_version}). {args.note}".rstrip(), "",
      f"The first {args.flights} flights of a collection of each look (160x120 fisheye frames, one "
      "chunk a frame), written into a new file by `DatasetWriter` a flight at a time, and read back "
      f"whole; medians of {args.repeats} writes in alternating order, all in one process. Same bytes: "
      "whether every write of the same flights gave the same file.", "",
      "| look | filter | bytes a frame | writer samples/s | reader samples/s | same bytes |",
      "|---|---|---:|---:|---:|---|", *rows, "",
      f"End-to-end `collect.run` of {args.samples:,} single-label samples, one worker, median of "
      f"{args.repeats}: {lzf:,.0f} samples/s with lzf, {gzip:,.0f} with gzip level 1 "
      f"({gzip / lzf:.2f}x). The dataset writes images with {compression_name()} (docs/decisions.md).", END]
  section = "\n".join(lines)
  print(section)
  if not args.no_write:
    docs.write_section("compression", section)


if __name__ == "__main__":
  main()
