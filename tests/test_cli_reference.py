"""docs/cli.md is what the parser prints, and each subcommand's --help lists what a user turns."""

import os
import pathlib
import subprocess
import sys

import pytest

from tello_mj.cli import reference

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_docs_cli_md_is_generated_from_the_parser():
  assert (ROOT / "docs" / "cli.md").read_text() == reference.page(), \
      "docs/cli.md is stale: python -m tello_mj.cli.reference > docs/cli.md"


@pytest.mark.parametrize("command", ["train", "dagger"])
def test_the_help_the_command_prints_is_the_pages_and_short(command):
  printed = subprocess.run([sys.executable, "-m", "tello_mj.cli", command, "--help"], capture_output=True, text=True,
                           env={**os.environ, "COLUMNS": "110"}, check=True).stdout.rstrip()
  assert printed == reference.help_texts()[command]
  options = [line.split()[0] for line in printed.splitlines() if line.startswith("  --")]
  assert "--config" in options and len(options) <= 15, options
