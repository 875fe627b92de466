"""The replay loop, once: every backend that is handed the shared draws runs through it.

Brian 2, the PyNN simulators and the fixed-point engine do not draw anything
themselves. For each seed they receive the connections, initial voltages and
Poisson spikes of :func:`scpg.instantiation.prepare_inputs` and simulate exactly
those (:meth:`ReplayBackend.run_inputs`), so that two backends differ by their
numerics only.
"""

from __future__ import annotations

from typing import Sequence

from scpg.backends.base import BackendBase, check_run
from scpg.instantiation import RunInputs, prepare_inputs
from scpg.model.connectivity import Connections
from scpg.model.network import Network
from scpg.results import SimulationResult
from scpg.sensors.schedule import Stimulus


class ReplayBackend(BackendBase):
    """A backend that simulates given draws; subclasses implement :meth:`run_inputs`."""

    def run(self, network: Network, stimulus: Stimulus | None, duration_ms: float, seeds: Sequence[int],
            connections: Sequence[Connections] | None = None) -> list[SimulationResult]:
        """One result per seed: the checks of :func:`~scpg.backends.base.check_run`, the draws, the run."""
        run = check_run(self, network, stimulus, duration_ms, seeds, connections)
        self.check(network)
        return [self.run_inputs(network, run.stimulus,
                                prepare_inputs(network, run.stimulus, duration_ms, seed,
                                               None if run.connections is None else run.connections[k],
                                               checked_steps=run.n_steps))
                for k, seed in enumerate(run.seeds)]

    def check(self, network: Network) -> None:
        """Refuse what this simulator cannot express beyond the declared capabilities (default: nothing)."""

    def run_inputs(self, network: Network, stimulus: Stimulus, inputs: RunInputs) -> SimulationResult:
        """Simulate one run with the given draws."""
        raise NotImplementedError
