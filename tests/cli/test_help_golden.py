"""``scpg robot --help`` is a contract users script against: a refactor of the records behind the flags
(nested records, shared declarations) keeps it byte for byte. ``golden/robot_help.txt`` was written by
``COLUMNS=100 scpg robot --help`` before the records moved; a deliberate change to a flag rewrites it."""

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
