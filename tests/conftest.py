import os

import matplotlib
import pytest

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")
# Brian's C++ (Cython extensions, standalone programs) built at -O0: a cold build of the paper network takes about
# half as long, with the same spikes (the tests compare them with the engine's). One test builds at Brian's own flags
# (tests/backends/test_brian2.py, the standalone run); subprocesses inherit the setting.
os.environ.setdefault("SCPG_BRIAN2_OPT", "0")


@pytest.fixture(autouse=True)
def _close_figures():
    """Reset global plotting state between tests."""
    yield
    import matplotlib.pyplot as plt

    plt.close("all")
