"""Writes a benchmark's markdown section into docs/benchmarks.md between its markers."""

import pathlib

DOCS = pathlib.Path(__file__).resolve().parent.parent / "docs" / "benchmarks.md"


def markers(name: str) -> tuple[str, str]:
  return f"<!-- {name}:begin -->", f"<!-- {name}:end -->"


def write_section(name: str, section: str) -> None:
  """Replaces the section `name` (text between its markers, markers included) or appends it."""
  begin, end = markers(name)
  text = DOCS.read_text() if DOCS.exists() else "# Benchmarks\n\n"
  if begin in text:
    text = text[:text.index(begin)] + section + text[text.index(end) + len(end):]
  else:
    text = text.rstrip() + "\n\n" + section + "\n"
  DOCS.write_text(text)
