"""The seeded engine reproduces its committed golden spikes exactly (both kernels)."""

import numpy as np
import pytest
from regenerate import CASES, HERE  # noqa: E402  (on sys.path via conftest)

from scpg.backends.native import NativeBackend
from scpg.backends.native.kernels import KERNELS


@pytest.mark.parametrize("name", sorted(CASES))
@pytest.mark.parametrize("kernel", sorted(KERNELS))
def test_golden_spikes(name, kernel):
    golden = np.load(HERE / f"{name}.npz")
    make, stim, duration, seed = CASES[name]
    from scpg.sensors import paper_protocol

    r = NativeBackend(kernel).run(make(), paper_protocol(stim) if stim else None, duration, [seed])[0]
    assert len(golden["times_ms"]) > 500
    np.testing.assert_array_equal(r.spikes.times_ms, golden["times_ms"])
    np.testing.assert_array_equal(r.spikes.senders, golden["senders"])
