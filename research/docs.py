"""Writes a benchmark's markdown section into docs/benchmarks.md (or another docs page) between
its markers."""

import pathlib

DOCS = pathlib.Path(__file__).resolve().parent.parent / "docs" / "benchmarks.md"
RESULTS = DOCS.parent / "research" / "results.md"
ROOT = DOCS.parent.parent
IMG = DOCS.parent / "img"  # the docs' pictures


def markers(name: str) -> tuple[str, str]:
  return f"<!-- {name}:begin -->", f"<!-- {name}:end -->"


def write_section(name: str, section: str, doc: pathlib.Path = DOCS) -> None:
  """Replaces the section `name` (text between its markers, markers included) or appends it."""
  begin, end = markers(name)
  text = doc.read_text() if doc.exists() else f"# {doc.stem.capitalize()}\n\n"
  if begin in text:
    text = text[:text.index(begin)] + section + text[text.index(end) + len(end):]
  else:
    text = text.rstrip() + "\n\n" + section + "\n"
  doc.write_text(text)
