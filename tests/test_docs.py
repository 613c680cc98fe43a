"""Numbers in the docs that are generated from other tables stay in step with them."""

import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))

import results_summary  # noqa: E402

import docs  # noqa: E402


def test_the_results_summary_is_generated_from_the_tables_below_it():
  text = docs.RESULTS.read_text()
  assert text.index("<!-- summary:begin -->") < text.index("<!-- shipped:begin -->")
  current = results_summary.section(text, "summary") + docs.markers("summary")[1]
  assert current == results_summary.summary(text)
  assert "| **89.5%** | **3.4%** |" in current  # the shipped model's row, from its section
