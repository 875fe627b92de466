"""Fixtures for backend tests."""

import pytest


@pytest.fixture
def spinnaker_home(tmp_path, monkeypatch):
    """A HOME with a virtual-board ~/.spynnaker.cfg, and a working folder for sPyNNaker's reports."""
    (tmp_path / ".spynnaker.cfg").write_text("[Machine]\nvirtual_board = True\nversion = 5\n")
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.chdir(tmp_path)
    return tmp_path
