"""``scpg robot --help`` and ``scpg run --help`` are contracts users script against: a refactor of the records
behind the flags (nested records, shared declarations, flags from record fields) keeps them byte for byte.
``golden/*_help.txt`` were written by ``COLUMNS=100 scpg CMD --help`` before the records moved; a deliberate
change to a flag rewrites them."""

import os
import subprocess
import sys
from pathlib import Path

GOLDEN = Path(__file__).parent / "golden"


def help_text(command: str) -> str:
    env = {**os.environ, "COLUMNS": "100"}
    return subprocess.run([sys.executable, "-m", "scpg", command, "--help"], capture_output=True, text=True,
                          env=env, check=True).stdout


def test_robot_help_is_byte_equal_to_the_golden():
    assert help_text("robot") == (GOLDEN / "robot_help.txt").read_text()


def test_run_help_is_byte_equal_to_the_golden():
    """``scpg run``'s flags now come from ``RunOptions``' fields (the stimulus flags a mutually exclusive group)."""
    assert help_text("run") == (GOLDEN / "run_help.txt").read_text()


def test_compare_help_is_byte_equal_to_the_golden():
    """``scpg compare``'s flags come from ``CompareOptions``' fields."""
    assert help_text("compare") == (GOLDEN / "compare_help.txt").read_text()
