"""What the integer engines (SpiNNaker's and Loihi's) share: one run loop, and the order of a tick's spikes.

:class:`IntegerEngine` owns what both do around their kernel: the replayed input spikes sorted
into ticks, the output buffer of listed cell spikes (at most :data:`MAX_LISTED_SPIKES`, and a
kernel counts past its end without writing, so that a run that would overflow is refused
with one line instead of writing out of bounds), the merged spike record and the result.
An engine says how it quantises a network (:meth:`IntegerEngine.quantise`) and runs its
kernel (:meth:`IntegerEngine.simulate`).

Both engines replay the shared draws tick by tick: after the neurons of tick ``t`` have been
updated, the cells that fired, then the Poisson sources that fired in that tick, send their
weights. :func:`scpg.backends.integer_kernels.tick_sender` gives the presynaptic index (lowered numbering) of the ``k``-th
candidate of the tick, or -1 for a cell that did not fire; loop ``k`` over
``n_cells + (src_ptr[t + 1] - src_ptr[t])``. :func:`merged_spikes` turns what they list into one
spike record.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numpy as np

from scpg.backends.replay import ReplayBackend
from scpg.errors import ConfigError
from scpg.instantiation import RunInputs
from scpg.jit import HAVE_NUMBA
from scpg.model.network import Network
from scpg.results import SimulationResult, SpikeData, Timings
from scpg.sensors.schedule import Stimulus

#: Most cell spikes one integer-engine run lists (16 bytes each, 800 MB at the cap).
MAX_LISTED_SPIKES = 50_000_000

def merged_spikes(out_steps: np.ndarray, out_cells: np.ndarray, n_out: int, src_steps: np.ndarray,
                  src_cells: np.ndarray, n_cells: int, slices: dict, n_steps: int, dt_ms: float) -> SpikeData:
    """An integer engine's listed cell spikes (the first ``n_out``) and the sources' spikes (numbered after
    the ``n_cells`` cells) as one :class:`SpikeData`, in step then cell order, stamped ``(step + 1) dt``."""
    steps = np.concatenate([out_steps[:n_out], src_steps])
    cells = np.concatenate([out_cells[:n_out], src_cells + n_cells])
    order = np.lexsort((cells, steps))
    return SpikeData((steps[order] + 1) * dt_ms, cells[order].astype(np.int32), dict(slices), n_steps * dt_ms)


def spike_capacity(n_steps: int, n_cells: int) -> int:
    """Length of the output buffer: every cell firing every tick, or :data:`MAX_LISTED_SPIKES` if fewer."""
    return min(n_steps * n_cells, MAX_LISTED_SPIKES)


class IntegerEngine(ReplayBackend):
    """An engine in integer arithmetic that replays the shared draws tick by tick (needs numba).

    Subclasses implement :meth:`quantise` and :meth:`simulate`; :meth:`run_inputs` does the rest.
    """

    def __init__(self):
        if not HAVE_NUMBA:  # pragma: no cover
            raise ImportError(f"the {self.name} backend needs numba")

    def quantise(self, network: Network, inputs: RunInputs) -> Any:
        """The network in the engine's integer form; must have ``n_cells`` and ``slices``."""
        raise NotImplementedError

    def simulate(self, q: Any, inputs: RunInputs, src_ptr: np.ndarray, src_cells: np.ndarray,
                 out_steps: np.ndarray, out_cells: np.ndarray) -> tuple[int, dict, dict]:
        """Run the kernel; ``(spikes listed, counted past the buffer too; settings; diagnostics)``."""
        raise NotImplementedError

    def run_inputs(self, network: Network, stimulus: Stimulus, inputs: RunInputs) -> SimulationResult:
        t0 = time.perf_counter()
        q = self.quantise(network, inputs)
        n = inputs.n_steps
        order = np.argsort(inputs.source_steps, kind="stable")
        src_steps, src_cells = inputs.source_steps[order], inputs.source_cells[order]
        src_ptr = np.searchsorted(src_steps, np.arange(n + 1)).astype(np.int64)
        cap = spike_capacity(n, q.n_cells)
        out_steps = np.zeros(cap, np.int64)
        out_cells = np.zeros(cap, np.int64)
        src_cells = src_cells.astype(np.int64)
        # a call of no steps loads (or compiles) the kernel: setup, so that run_s is the loop alone
        self.simulate(q, replace(inputs, n_steps=0), src_ptr[:1], src_cells[:0], out_steps[:0], out_cells[:0])
        t_setup = time.perf_counter() - t0
        n_out, settings, diagnostics = self.simulate(q, inputs, src_ptr, src_cells, out_steps, out_cells)
        t_run = time.perf_counter() - t0 - t_setup
        if n_out > cap:
            raise ConfigError(f"the run fired {n_out} cell spikes; allowed: at most {cap} per {self.name} run "
                              f"(MAX_LISTED_SPIKES): a shorter run, or several")
        spikes = merged_spikes(out_steps, out_cells, n_out, src_steps, src_cells, q.n_cells, q.slices, n, network.dt)
        wall = time.perf_counter() - t0
        return SimulationResult(spikes, network, stimulus, inputs.seed, self.name, network.dt, wall,
                                connections=inputs.connections, info=self.backend_info(settings, diagnostics),
                                timings=Timings(total_s=wall, setup_s=t_setup, run_s=t_run))
