"""What the integer engines (SpiNNaker's and Loihi's) share: one run loop, and the order of a tick's spikes.

:class:`IntegerEngine` owns what both do around their kernel: the replayed input spikes sorted
into ticks, the output buffer of listed cell spikes (at most :data:`MAX_LISTED_SPIKES`, and a
kernel counts past its end without writing, so that a run that would overflow is refused
with one line instead of writing out of bounds), the merged spike record and the result.
An engine says how it quantises a network (:meth:`IntegerEngine.quantise_connections`), what
its state is at the start (:meth:`IntegerEngine.initial_state`) and how its kernel advances that
state by some ticks (:meth:`IntegerEngine.advance_state`). A batch run advances it once, over
the whole run; a streaming :class:`IntegerSession` (``open``) advances the same state a few ticks
at a time, drawing the sensor's spikes as the native engine's session draws them, so that the
chunks of a session are, spike for spike, the run of the same stimulus.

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
from scpg.errors import ConfigError, check_number
from scpg.instantiation import (
    RunInputs,
    RunSeeds,
    bernoulli_probability,
    build_connections,
    chunk_rates_hz,
    draw_source_block,
    initial_voltages,
    source_probabilities,
)
from scpg.jit import HAVE_NUMBA
from scpg.model.connectivity import Connections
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

    Subclasses implement :meth:`quantise_connections`, :meth:`initial_state`, :meth:`advance_state`,
    :meth:`settings` and :meth:`diagnostics`; :meth:`run_inputs` (a batch run) and :meth:`open` (a
    streaming session) do the rest, with the same kernel on the same state.
    """

    def __init__(self):
        if not HAVE_NUMBA:  # pragma: no cover
            raise ImportError(f"the {self.name} backend needs numba")

    def quantise_connections(self, network: Network, connections: Connections) -> Any:
        """The network with these synapses in the engine's integer form; must have ``n_cells`` and ``slices``."""
        raise NotImplementedError

    def quantise(self, network: Network, inputs: RunInputs) -> Any:
        """The network of one run's draws in the engine's integer form (:meth:`quantise_connections`)."""
        return self.quantise_connections(network, inputs.connections)

    def initial_state(self, q: Any, v_init_mv: np.ndarray) -> tuple[np.ndarray, ...]:
        """The kernel's state at tick 0: voltages from ``v_init_mv`` (mV, the LIF cells), nothing else in flight."""
        raise NotImplementedError

    def advance_state(self, q: Any, state: tuple[np.ndarray, ...], t0: int, n_steps: int, src_ptr: np.ndarray,
                      src_cells: np.ndarray, out_steps: np.ndarray, out_cells: np.ndarray) -> tuple[int, tuple]:
        """Advance ``state`` in place by ticks ``t0 .. t0 + n_steps`` (``src_ptr``/``src_cells``: the sources' spikes
        of those ticks, chunk-relative); ``(cell spikes, counted past the buffer too; the kernel's counters)``."""
        raise NotImplementedError

    def settings(self, q: Any) -> dict:
        """The engine's settings for network ``q``, for the provenance record."""
        return {}

    def diagnostics(self, q: Any, counters: tuple) -> dict:
        """What the quantisation and the kernel's ``counters`` (summed over a run) say about the arithmetic."""
        return {}

    def simulate(self, q: Any, inputs: RunInputs, src_ptr: np.ndarray, src_cells: np.ndarray,
                 out_steps: np.ndarray, out_cells: np.ndarray) -> tuple[int, dict, dict]:
        """Run the kernel over the whole run from the initial state; ``(spikes listed, counted past the buffer
        too; settings; diagnostics)``."""
        state = self.initial_state(q, inputs.v_init_mv)
        n_out, counters = self.advance_state(q, state, 0, inputs.n_steps, src_ptr, src_cells, out_steps, out_cells)
        return n_out, self.settings(q), self.diagnostics(q, counters)

    def open(self, network: Network, seeds, connections=None) -> "IntegerSession":
        """A streaming session of one network per seed (:class:`IntegerSession`)."""
        return IntegerSession(self, network, seeds, connections)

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
        t_setup, cpu0 = time.perf_counter() - t0, time.process_time()
        n_out, settings, diagnostics = self.simulate(q, inputs, src_ptr, src_cells, out_steps, out_cells)
        t_run, cpu_run = time.perf_counter() - t0 - t_setup, time.process_time() - cpu0
        if n_out > cap:
            raise ConfigError(f"the run fired {n_out} cell spikes; allowed: at most {cap} per {self.name} run "
                              f"(MAX_LISTED_SPIKES): a shorter run, or several")
        spikes = merged_spikes(out_steps, out_cells, n_out, src_steps, src_cells, q.n_cells, q.slices, n, network.dt)
        wall = time.perf_counter() - t0
        return SimulationResult(spikes, network, stimulus, inputs.seed, self.name, network.dt, wall,
                                connections=inputs.connections, info=self.backend_info(settings, diagnostics),
                                timings=Timings(total_s=wall, setup_s=t_setup, run_s=t_run, run_cpu_s=cpu_run))


#: Ticks a session's kernel call advances at most (its listing buffers hold every cell firing every tick).
SESSION_CHUNK = 1000


class IntegerSession:
    """An integer engine's networks advanced a few ticks at a time (a :class:`~scpg.backends.base.Session`).

    The same protocol as :class:`~scpg.backends.native.engine.NativeSession`: ``advance(n_steps, rate_hz)``
    returns uint8 spikes (B, n_steps, cells + sources) in the lowered numbering. Each network's synapses,
    initial voltages and sensor spikes come from its seed as in every backend (``RunSeeds``): the sources
    are drawn chunk by chunk from the seed's input stream with the native session's rule (one uniform per
    step and source, below ``rate dt``), which is the stream :func:`~scpg.instantiation.prepare_inputs`
    draws for a batch run; the kernel state (voltages, ring buffers, currents, countdowns) persists between
    calls. So a session advanced at a stimulus' rates gives the batch run's spikes, spike for spike,
    whatever the chunks. The kernel's counters (ring-buffer saturations, current wraps, ...) are summed per
    network in :attr:`diagnostics`.
    """

    def __init__(self, engine: IntegerEngine, network: Network, seeds, connections=None):
        engine.capabilities.check_dt(engine.name, network.dt)
        engine.check(network)
        self.engine, self.network = engine, network
        self.seeds = [RunSeeds.from_seed(s) for s in seeds]
        if not self.seeds:
            raise ConfigError("seeds = [] is not allowed; allowed: at least one seed")
        if connections is None:
            connections = [build_connections(network, s.connectivity) for s in self.seeds]
        elif len(connections) != len(self.seeds):
            raise ConfigError(f"connections has {len(connections)} entries for {len(self.seeds)} seeds; "
                              "allowed: one per seed")
        self.connections = list(connections)
        self._q = [engine.quantise_connections(network, c) for c in self.connections]
        self._v0 = [initial_voltages(network, s.initial_voltage) for s in self.seeds]
        self._state = [engine.initial_state(q, v0) for q, v0 in zip(self._q, self._v0)]
        self._rngs = [np.random.default_rng(s.input_spikes) for s in self.seeds]
        self._counters: list[tuple | None] = [None] * len(self.seeds)
        self.n_cells = self._q[0].n_cells
        self.n_sources = sum(p.size for p in network.populations if p.is_source)
        self.step = 0
        self._out_steps = np.zeros(SESSION_CHUNK * max(self.n_cells, 1), np.int64)
        self._out_cells = np.zeros_like(self._out_steps)
        self.warm_up()       # loads (or compiles) the kernel: setup, so that the first advance is the loop alone

    @property
    def dt(self) -> float:
        return self.network.dt

    @property
    def t_ms(self) -> float:
        """Simulated time so far, in ms."""
        return self.step * self.network.dt

    @property
    def n_networks(self) -> int:
        return len(self.seeds)

    @property
    def slices(self) -> dict[str, tuple[int, int]]:
        return dict(self._q[0].slices)

    @property
    def diagnostics(self) -> list[dict]:
        """Per network, what the engine reports of a run (:meth:`IntegerEngine.diagnostics`) over the ticks so far."""
        return [self.engine.diagnostics(q, c if c is not None else ()) for q, c in zip(self._q, self._counters)]

    def warm_up(self) -> None:
        """Load the compiled kernel with a call of no ticks (the state is left as it is)."""
        self.engine.advance_state(self._q[0], self._state[0], self.step, 0, np.zeros(1, np.int64),
                                  np.zeros(0, np.int64), self._out_steps[:0], self._out_cells[:0])

    def advance(self, n_steps: int, rate_hz=None, source_rates_hz=None) -> np.ndarray:
        """Simulate ``n_steps`` ticks with the sensor population at ``rate_hz`` (Hz: a scalar, one per network
        (B,), or per network and tick (B, n_steps); ``None``: silent); uint8 spikes (B, n_steps, cells + sources).
        ``source_rates_hz``: one rate per source cell instead (as the native session's)."""
        p_one = _scalar_probability(n_steps, rate_hz, self.dt)
        if source_rates_hz is not None:
            n = int(check_number("n_steps", n_steps, low=1, high=10**8, integer=True))
            p_one = source_probabilities(self.n_networks, self.n_sources, source_rates_hz, self.dt)
        elif p_one is None:       # the general path checks (and refuses) what it must
            p = bernoulli_probability(chunk_rates_hz(self.n_networks, n_steps, rate_hz), self.dt)
            n = p.shape[1]
        else:                   # a closed loop's call: one rate for every tick; the same draws, less work
            n = n_steps
        n_cells, n_src = self.n_cells, self.n_sources
        out = np.zeros((self.n_networks, n, n_cells + n_src), dtype=np.uint8)
        for b, (q, state, rng) in enumerate(zip(self._q, self._state, self._rngs)):
            src = out[b, :, n_cells:]
            if n_src and p_one is not None:     # a scalar, or a row per network (one rate per source cell)
                np.less(rng.random((n, n_src)), p_one if np.ndim(p_one) == 0 else p_one[b], out=src, casting="unsafe")
            elif n_src:
                draw_source_block(rng, p[b], n_src, out=src)
            for first in range(0, n, SESSION_CHUNK):
                k = min(SESSION_CHUNK, n - first)
                s, c = np.nonzero(src[first:first + k])
                src_ptr = np.searchsorted(s, np.arange(k + 1)).astype(np.int64)
                n_out, counters = self.engine.advance_state(q, state, self.step + first, k, src_ptr,
                                                            c.astype(np.int64), self._out_steps, self._out_cells)
                out[b, first + self._out_steps[:n_out], self._out_cells[:n_out]] = 1
                seen = self._counters[b]
                self._counters[b] = counters if seen is None else tuple(x + y for x, y in zip(seen, counters))
        self.step += n
        return out

    def reset_state(self) -> None:
        """Put every network back to its initial state (the seed's initial voltages, empty ring buffers, no
        current, no countdown), keeping the clock, the synapses and the Poisson streams: the lock-up recovery."""
        self._state = [self.engine.initial_state(q, v0) for q, v0 in zip(self._q, self._v0)]


def _scalar_probability(n_steps, rate_hz, dt: float) -> float | None:
    """The per-tick spike probability of a plain scalar rate (Hz) in range with a whole ``n_steps``, else ``None``
    (as the native session's: one uniform per tick and source below it is the rule of every path)."""
    if type(n_steps) is not int or not 1 <= n_steps <= 10**8 or type(rate_hz) not in (float, int):
        return None
    p = rate_hz * dt * 1e-3
    return p if 0.0 <= p <= 1.0 else None
