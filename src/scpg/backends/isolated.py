"""Run a backend in a fresh process.

NEST, NEURON and sPyNNaker keep process-wide state (one kernel, one ``h``, one
SpiNNaker data view), and NEST and NEURON in one process can crash it. An
:class:`IsolatedBackend` runs each ``run`` call in a new ``spawn``-ed process and
returns its results; the Neo blocks stay behind (spike data is what comes back).
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from typing import Sequence

from scpg.backends.base import SimulationResult, get_backend
from scpg.model.connectivity import Connections
from scpg.model.network import Network
from scpg.sensors.schedule import Stimulus

#: Backends whose simulator has process-global state.
STATEFUL_BACKENDS = ("brian2-standalone", "nest", "neuron", "spinnaker")


def _run(name: str, options: dict, args: tuple) -> list[SimulationResult]:
    results = get_backend(name, **options).run(*args)
    for r in results:
        r.extra.pop("blocks", None)
    return results


class IsolatedBackend:
    """Backend ``name`` (built with ``options``), each run in its own process."""

    def __init__(self, name: str, **options):
        get_backend(name, **options)  # fail fast here (missing extra, bad option), not in the child
        self.name = name
        self.options = options

    def run(self, network: Network, stimulus: Stimulus | None, duration_ms: float, seeds: Sequence[int],
            connections: Sequence[Connections] | None = None) -> list[SimulationResult]:
        with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn")) as pool:
            return pool.submit(_run, self.name, self.options,
                               (network, stimulus, duration_ms, list(seeds), connections)).result()


def backend_for(name: str, **options):
    """``get_backend(name)``, isolated in its own process where the simulator needs it."""
    return IsolatedBackend(name, **options) if name in STATEFUL_BACKENDS else get_backend(name, **options)
