"""Files written whole or not at all: each goes to a new `NAME.tmp` (whatever was there, a link
included, is removed first, never written through) and replaces `NAME` only once it is complete
and synced to the disk, so a full disk, a kill or a power cut leaves the previous version (or
none), never half a file, and no `.tmp` stays behind after an error."""

import errno
import json
import os
import pathlib
from collections.abc import Callable

import numpy as np

NO_SPACE = (errno.ENOSPC, errno.EDQUOT)
OTHER = "check that its folder exists and can be written, then rerun"


def _reason(error: OSError) -> str:
  return "no space left on device" if error.errno == errno.ENOSPC else (error.strerror or str(error))


def atomic_write(path, write: Callable, then: str = "free space and rerun") -> None:
  """Calls write(binary file) on a temporary file, then moves it over `path`.

  An OSError becomes one whose message names the file and what to do (`then` when the disk or
  quota is full, OTHER otherwise); the temporary file is removed.
  """
  path = pathlib.Path(path)
  tmp = path.with_name(path.name + ".tmp")
  try:
    tmp.unlink(missing_ok=True)  # a stale one, or a link: removed itself, never written through
    with os.fdopen(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o666),
                   "wb") as f:
      write(f)
      f.flush()
      os.fsync(f.fileno())  # on the disk before it replaces the old version
    os.replace(tmp, path)
  except OSError as e:
    tmp.unlink(missing_ok=True)
    raise OSError(f"{_reason(e)} while writing {path}; {then if e.errno in NO_SPACE else OTHER}") from None


def write_text(path, text: str, then: str = "free space and rerun") -> None:
  atomic_write(path, lambda f: f.write(text.encode()), then)


def write_json(path, value, indent: int | None = 2, then: str = "free space and rerun") -> None:
  write_text(path, json.dumps(value, indent=indent) + "\n", then)


def write_png(path, image: np.ndarray, then: str = "free space and rerun") -> None:
  import cv2
  ok, data = cv2.imencode(".png", image)
  if not ok:
    raise OSError(f"OpenCV cannot encode {path} as PNG")
  atomic_write(path, lambda f: f.write(data.tobytes()), then)
