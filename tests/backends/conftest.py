"""Helpers for backend tests: skip (with the reason) where a simulator is not installed."""

import importlib.util

import pytest


def require(module: str, extra: str):
    """Skip the calling test module unless ``module`` imports; the reason names the extra."""
    if importlib.util.find_spec(module) is None:
        pytest.skip(f"{module} is not installed (pip install 'scpg[{extra}]')", allow_module_level=True)


@pytest.fixture
def spinnaker_home(tmp_path, monkeypatch):
    """A HOME with a virtual-board ~/.spynnaker.cfg, and a working folder for sPyNNaker's reports."""
    (tmp_path / ".spynnaker.cfg").write_text("[Machine]\nvirtual_board = True\nversion = 5\n")
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.chdir(tmp_path)
    return tmp_path
