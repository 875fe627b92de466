import os

import matplotlib
import pytest

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(autouse=True)
def _close_figures():
    """Reset global plotting state between tests."""
    yield
    import matplotlib.pyplot as plt

    plt.close("all")
