"""A one-line progress bar for long jobs: count, rate, ETA. Redraws in place on a terminal and
prints a line every 10% elsewhere (CI logs). An error message printed after it starts with
`clear(stream)`, so that on a terminal it replaces the bar's line instead of running on after it."""

import sys
import time

_stop = False  # a SIGINT came (`interrupt`): long loops raise KeyboardInterrupt at their next check


def interrupt(signum=None, frame=None) -> None:
  """The command line's SIGINT handler. It only records the request, which the long loops honour
  at their next `check_interrupt` (each progress update, training batch and wait for a worker):
  Python drops a KeyboardInterrupt raised inside a garbage collector's callback (it prints
  "Exception ignored" and runs on), where a handler that raises at once may land. A second SIGINT
  raises at once."""
  global _stop
  if _stop:
    raise KeyboardInterrupt
  _stop = True


def check_interrupt() -> None:
  """Raises KeyboardInterrupt where `interrupt` recorded a SIGINT."""
  if _stop:
    raise KeyboardInterrupt


def reset_interrupt() -> None:
  global _stop
  _stop = False


def clear(stream) -> str:
  """What erases a bar's line on `stream` before other output: on a terminal only."""
  return "\r\033[K" if getattr(stream, "isatty", lambda: False)() else ""


def _clock(seconds: float) -> str:
  seconds = int(max(0, seconds))
  h, rest = divmod(seconds, 3600)
  return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60}:{rest % 60:02d}"


class Progress:
  """Args: total work units, a label, the unit name; `start` units were done before this run."""

  def __init__(self, total: int, label: str, unit: str = "samples", start: int = 0, stream=None):
    self.total, self.label, self.unit, self.start = total, label, unit, start
    self.stream = stream if stream is not None else sys.stderr
    self.tty = getattr(self.stream, "isatty", lambda: False)()
    self._t0 = time.monotonic()
    self._last_draw = 0.0
    self._next_tenth = 1

  def update(self, done: int, extra: str = "") -> None:
    check_interrupt()
    now = time.monotonic()
    rate = (done - self.start) / max(now - self._t0, 1e-9)
    eta = (self.total - done) / rate if rate > 0 else float("inf")
    line = (f"{self.label} {done:,}/{self.total:,} {self.unit}  {rate:,.0f}/s  "
            f"ETA {_clock(eta) if eta != float('inf') else '?'}  {extra}").rstrip()
    if self.tty:
      if now - self._last_draw >= 0.25 or done >= self.total:
        self.stream.write("\r" + line + "\033[K")
        self.stream.flush()
        self._last_draw = now
    elif self.total and done * 10 >= self._next_tenth * self.total:
      self._next_tenth = done * 10 // self.total + 1
      self.stream.write(line + "\n")
      self.stream.flush()

  def note(self, text: str) -> None:
    """Shows, on a terminal, what the job does before its first unit is done (loading, compiling);
    the next line drawn replaces it (logs get the 10% lines only)."""
    if self.tty:
      self.stream.write(f"\r{self.label} {self.start:,}/{self.total:,} {self.unit}  {text}\033[K")
      self.stream.flush()

  def close(self) -> None:
    if self.tty:
      self.stream.write("\n")
      self.stream.flush()

  @property
  def seconds(self) -> float:
    return time.monotonic() - self._t0
