"""Regenerate the golden spike files: ``python tests/regression/regenerate.py``.

Run it only when a change of the engine's numerics is intended, and say so in the commit. The cases
use the ``paper-v3`` preset, which no later calibration changes, so that they watch the engine alone
(the files were made with ``paper`` when it was that preset).
"""

from functools import partial
from pathlib import Path

import numpy as np

from scpg.backends.native import NativeBackend
from scpg.model import cpg_ab_network, paper_network
from scpg.sensors import paper_protocol

HERE = Path(__file__).parent
CASES = {
    "paper_steps_seed1": (partial(paper_network, calibration="paper-v3"), "paper-steps", 2000.0, 1),
    "cpg_ab_seed2": (partial(cpg_ab_network, calibration="paper-v3"), None, 1000.0, 2),
}


def simulate(name: str):
    make, stim, duration, seed = CASES[name]
    return NativeBackend("numpy").run(make(), paper_protocol(stim) if stim else None, duration, [seed])[0]


if __name__ == "__main__":
    for name in CASES:
        r = simulate(name)
        np.savez_compressed(HERE / f"{name}.npz", times_ms=r.spikes.times_ms, senders=r.spikes.senders)
        print(name, len(r.spikes.times_ms), "spikes")
