"""The built-in engine: batched, seeded, streaming.

``NativeBackend.run`` simulates one independent network per seed (own synapses,
own initial voltages, own Poisson input) in one call. ``NativeBackend.open``
returns a :class:`NativeSession` that advances ``k`` steps at a time at the
current sensor rate, for closed-loop use.

A network's spikes depend only on its seed, never on the batch it runs in.
"""

from __future__ import annotations

import time
from functools import partial
from typing import Sequence

import numpy as np

from scpg import jit
from scpg.backends.base import Agreement, BackendBase, Capabilities, check_run
from scpg.backends.native.compiled import CompiledBatch, compile_batch
from scpg.backends.native.kernels import KERNELS, EngineState, default_kernel
from scpg.backends.registry import BackendSpec
from scpg.errors import ConfigError, check_choice, check_number
from scpg.instantiation import (
    RunSeeds,
    bernoulli_probability,
    build_connections,
    chunk_rates_hz,
    draw_source_block,
    initial_voltages,
    run_connections,
    source_probabilities,
)
from scpg.lowering import spike_events
from scpg.model.connectivity import Connections, check_memory
from scpg.model.mismatch import Mismatch
from scpg.model.network import Network
from scpg.results import SimulationResult, SpikeData, Timings
from scpg.sensors.schedule import Stimulus

NATIVE = BackendSpec("native", "scpg.backends.native", "NativeBackend",
                     Capabilities(streams=True, batched_rates=True, resets_state=True, package="scpg",
                                  agreement=Agreement(identical=True)))

#: Steps simulated per kernel call in ``run`` (bounds memory: B x CHUNK x cells bytes).
CHUNK_STEPS = 1000


def session_bytes(network: Network, n_networks: int) -> float:
    """What a session of ``n_networks`` holds beside its synapses (bytes): the state (~6 float64 per cell) and
    one chunk of spikes."""
    return n_networks * sum(p.size for p in network.populations) * (48.0 + CHUNK_STEPS)


def compiled_stream():
    """The compiled :func:`~scpg.backends.native.kernels_jit.advance_stream` (its ahead-of-time build where fresh)."""
    return jit.compiled("scpg.backends.native.kernels_jit", "advance_stream")


class NativeSession:
    """A batch of networks that advances in chunks of steps (a :class:`~scpg.backends.base.Session`).

    Parameters
    ----------
    network : the description.
    seeds : one run seed per network.
    connections : optional pre-drawn synapses per network (default: drawn from each seed).
    kernel : ``numba`` (default where installed) or ``numpy``.
    parallel : the compiled kernel spreads the networks over numba's threads; ``False`` runs them in
        the calling thread with the GIL released (for callers that run sessions in their own threads).
    mismatch : device mismatch (:class:`~scpg.model.mismatch.Mismatch`), drawn from each seed; None: none.
    """

    def __init__(self, network: Network, seeds: Sequence[int], connections: Sequence[Connections] | None = None,
                 kernel: str | None = None, parallel: bool = True, checked: bool = False,
                 mismatch: Mismatch | None = None):
        self.network = network
        self.seeds = [RunSeeds.from_seed(s) for s in seeds]
        if not self.seeds:
            raise ConfigError("seeds = [] is not allowed; allowed: at least one seed")
        if connections is None:
            if not checked:       # a batch run checked its whole batch's memory once (NativeBackend.run)
                check_memory(network, len(self.seeds), session_bytes(network, len(self.seeds)))
            connections = [build_connections(network, s.connectivity, checked=True) for s in self.seeds]
        elif len(connections) != len(self.seeds):
            raise ConfigError(f"connections has {len(connections)} entries for {len(self.seeds)} seeds; "
                              "allowed: one per seed")
        gain = None
        if mismatch is not None:      # the mismatched synapses and bias gains of each seed (scpg.model.mismatch)
            drawn = [mismatch.draw(network, c, s.seed) for c, s in zip(connections, self.seeds)]
            connections, gain = [d[0] for d in drawn], np.stack([d[1] for d in drawn])
        self.connections = list(connections)
        self.mismatch = mismatch
        self.kernel_name = check_choice("kernel", kernel or default_kernel(), list(KERNELS))
        self._kernel = KERNELS[self.kernel_name]
        if self.kernel_name == "numba" and not parallel:
            self._kernel = partial(self._kernel, parallel=False)
        self.batch: CompiledBatch = compile_batch(network, self.connections, gain)
        if self.kernel_name == "numba":
            self.batch.kernel_arrays    # the compiled kernel's layouts (cell blocks, synapse runs): setup, not run
        v0 = np.stack([initial_voltages(network, s.initial_voltage) for s in self.seeds])
        self.state = EngineState.initial(self.batch, v0)
        self._rngs = [np.random.default_rng(s.input_spikes) for s in self.seeds]
        b = len(self.seeds)   # event buffers of capacity 0 for the dense path (nothing listed; count not read)
        self._no_events = (np.zeros((b, 0), np.int32), np.zeros((b, 0), np.int32), np.zeros(b, np.int64))
        if self.kernel_name == "numba":   # a call of no steps loads the kernel (JIT cache or ahead-of-time build):
            n, s = self.batch.n_cells, self.batch.n_sources   # setup, so that the first advance is the loop alone
            self._kernel(self.batch, self.state, np.zeros((b, 0, s), np.uint8), np.zeros((b, 0, n), np.uint8),
                         self._no_events)

    @property
    def dt(self) -> float:
        return self.network.dt

    @property
    def t_ms(self) -> float:
        """Simulated time so far, in ms."""
        return self.state.step * self.network.dt

    @property
    def n_networks(self) -> int:
        return self.batch.n_networks

    @property
    def slices(self) -> dict[str, tuple[int, int]]:
        return self.batch.slices

    def advance(self, n_steps: int, rate_hz=None, source_rates_hz=None) -> np.ndarray:
        """Simulate ``n_steps`` steps and return their spikes, uint8 (B, n_steps, cells + sources).

        The sensor population fires at ``rate_hz`` (Hz): a scalar, one value per network (B,),
        or per network and step (B, n_steps); ``None``: the sources are silent. ``source_rates_hz``
        (instead of ``rate_hz``): one rate per source cell for the whole chunk, (n_sources,) or (B, n_sources)
        (:func:`~scpg.instantiation.source_rates_hz`); equal rates give the spikes of that scalar ``rate_hz``.
        """
        return self._advance(n_steps, rate_hz, source_rates_hz=source_rates_hz)[0]

    def advance_events(self, n_steps: int, rate_hz=None) -> list[tuple[np.ndarray, np.ndarray]]:
        """Like :meth:`advance`, but return each network's ``(step, cell)`` spike lists (step then cell order).

        The compiled kernel lists the spikes as it makes them, into buffers kept between calls and
        sized for every spike the refractory periods allow, and writes no dense chunk. The numpy
        kernel, or a bound too large for the buffers, reads them from the dense chunk instead.
        Same spikes either way.
        """
        out, lists = self._advance(n_steps, rate_hz, events=True)
        if lists is None:
            return [spike_events(out[b]) for b in range(self.n_networks)]
        steps, cells, counts = lists
        if np.any(counts > steps.shape[1]) or np.any(counts < 0):   # pragma: no cover - the bound is exact
            raise RuntimeError("spike list overflow: the refractory bound was exceeded")
        return [(steps[b, :counts[b]].astype(np.int64), cells[b, :counts[b]].copy()) for b in range(self.n_networks)]

    def _advance(self, n_steps: int, rate_hz=None, events: bool = False, source_rates_hz=None):
        n_src = self.batch.n_sources
        p_one = self._scalar_probability(n_steps, rate_hz)
        if source_rates_hz is not None:    # one rate per source cell: the scalar path's draws, compared per cell
            n_steps = int(check_number("n_steps", n_steps, low=1, high=10**8, integer=True))
            p_cell = source_probabilities(self.n_networks, n_src, source_rates_hz, self.dt)
            src = np.empty((self.n_networks, n_steps, n_src), dtype=np.uint8)
            for b, rng in enumerate(self._rngs):
                np.less(rng.random((n_steps, n_src)), p_cell[b], out=src[b], casting="unsafe")
        elif p_one is not None:          # a closed loop's call: one rate for every step; the same draws, less work
            src = np.empty((self.n_networks, n_steps, n_src), dtype=np.uint8)
            for b, rng in enumerate(self._rngs):
                np.less(rng.random((n_steps, n_src)), p_one, out=src[b], casting="unsafe")
        else:
            rates = chunk_rates_hz(self.n_networks, n_steps, rate_hz)
            n_steps = rates.shape[1]
            p = bernoulli_probability(rates, self.dt)
            src = np.zeros((self.n_networks, n_steps, n_src), dtype=np.uint8)
            if n_src:
                for b, rng in enumerate(self._rngs):
                    draw_source_block(rng, p[b], n_src, out=src[b])
        lists = self._event_buffers(n_steps) if events and self.kernel_name == "numba" else None
        if lists is not None:     # the lists are the record: the dense chunk is a scratch buffer, never read
            self._kernel(self.batch, self.state, src, self._scratch[:, :n_steps], lists)
            return None, lists
        out = np.zeros((self.n_networks, n_steps, self.batch.n_cells + n_src), dtype=np.uint8)
        self._kernel(self.batch, self.state, src, out[:, :, : self.batch.n_cells], self._no_events)
        out[:, :, self.batch.n_cells:] = src
        return out, None

    def stream(self, n_steps: int, rate_hz: float, a: tuple[int, int], b: tuple[int, int]):
        """A closed loop's chunk in one compiled call: :meth:`advance` of one network at one scalar rate (Hz, the
        same draws), returning ``(count_a, count_b, step, cell)``: the spike counts (float64, per step) of the cells
        ``a`` and ``b`` (``(start, stop)``) and the chunk's spikes (:func:`~scpg.lowering.spike_events`' lists).
        ``None`` where the call is not of that kind (several networks, the numpy kernel, a rate out of range):
        the caller then takes :meth:`advance`. The arrays returned are the session's buffers, valid until the
        next call."""
        p = self._scalar_probability(n_steps, rate_hz)
        if p is None or self.n_networks != 1 or self.kernel_name != "numba":
            return None
        buffers = self.__dict__.setdefault("_stream", {}).get(n_steps)
        if buffers is None:
            lists = self._event_buffers(n_steps)
            if lists is None:
                return None
            buffers = self._stream[n_steps] = (
                np.empty((n_steps, self.batch.n_sources)), np.empty((1, n_steps, self.batch.n_sources), np.uint8),
                np.empty((1, n_steps, self.batch.n_cells), np.uint8), *(np.empty(l.shape, l.dtype) for l in lists),
                np.empty(n_steps), np.empty(n_steps), compiled_stream())
        uniforms, src, out, ev_step, ev_cell, ev_count, count_a, count_b, advance_stream = buffers
        self._rngs[0].random(out=uniforms)
        st = self.state
        advance_stream(st.step, n_steps, st.v, st.i_e, st.i_i, st.refrac, st.ring_e, st.ring_i, uniforms, p, a[0], a[1],
                       b[0], b[1], src, out, ev_step, ev_cell, ev_count, count_a, count_b, *self.batch.kernel_arrays)
        st.step += n_steps
        c = int(ev_count[0])
        if c > ev_step.shape[1]:    # pragma: no cover - the refractory bound is exact
            raise RuntimeError("spike list overflow: the refractory bound was exceeded")
        return count_a, count_b, ev_step[0, :c].astype(np.int64), ev_cell[0, :c].copy()

    def _scalar_probability(self, n_steps, rate_hz) -> float | None:
        """The per-step spike probability of a plain scalar rate (Hz) in range with a whole ``n_steps``, else
        ``None`` (the general path then checks and refuses what it must)."""
        if (type(n_steps) is not int or not 1 <= n_steps <= 10**8 or type(rate_hz) not in (float, int)
                or not self.batch.n_sources):
            return None
        p = rate_hz * self.dt * 1e-3
        return p if 0.0 <= p <= 1.0 else None

    #: Largest event buffers a session keeps (bytes), beyond which the dense chunk is read instead.
    EVENT_BUFFER_LIMIT = 512 * 2**20

    def _event_buffers(self, n_steps: int):
        """``(step, cell, count)`` buffers for a chunk of ``n_steps``: room for every spike the refractory
        periods allow (a cell spikes at most once per ``refrac + 1`` steps, a source once per step); kept
        between calls, so their pages are touched once. ``None`` where they would be too large."""
        caps = self.__dict__.setdefault("_caps", {})
        cap = caps.get(n_steps)
        if cap is None:
            cap = caps[n_steps] = (int(np.sum(np.ceil(n_steps / (self.batch.refrac_steps + 1.0))))
                                   + n_steps * self.batch.n_sources)
        if self.n_networks * cap * 8 > self.EVENT_BUFFER_LIMIT:
            return None
        buf = getattr(self, "_events", None)
        if buf is None or buf[0].shape[1] < cap or self._scratch.shape[1] < n_steps:
            buf = (np.empty((self.n_networks, cap), np.int32), np.empty((self.n_networks, cap), np.int32),
                   np.zeros(self.n_networks, np.int64))
            self._events = buf
            self._scratch = np.zeros((self.n_networks, n_steps, self.batch.n_cells), np.uint8)
        buf[2][:] = 0
        return buf

    def reset_state(self) -> None:
        """Put every network back to its initial state (the seed's initial voltages, no current, nothing in
        flight, no countdown), keeping the clock, the synapses and the Poisson streams: the lock-up recovery."""
        v0 = np.stack([initial_voltages(self.network, s.initial_voltage) for s in self.seeds])
        step = self.state.step
        self.state = EngineState.initial(self.batch, v0)
        self.state.step = step

    def warm_up(self) -> None:
        """Load the compiled kernels on a throwaway copy (same synapses), leaving this session's state alone."""
        NativeSession(self.network, [self.seeds[0].seed], connections=self.connections[:1],
                      kernel=self.kernel_name).advance(2)


class NativeBackend(BackendBase):
    """The built-in engine as a :class:`~scpg.backends.base.Backend`."""

    name = "native"

    def __init__(self, kernel: str | None = None, threads: int | None = None):
        """``threads``: thread groups a batch runs in (default: numba's thread count; see :func:`run_threads`)."""
        from scpg.errors import check_number

        self.capabilities = NATIVE.capabilities
        self.kernel = check_choice("kernel", kernel or default_kernel(), list(KERNELS))
        self.threads = None if threads is None else int(check_number("threads", threads, low=1, high=1024,
                                                                      integer=True))

    def open(self, network: Network, seeds: Sequence[int], connections=None) -> NativeSession:
        """A streaming session of one network per seed."""
        self.capabilities.check_dt(self.name, network.dt)
        return NativeSession(network, seeds, connections, self.kernel)

    def run(self, network: Network, stimulus: Stimulus | None, duration_ms: float, seeds: Sequence[int],
            connections: Sequence[Connections] | None = None,
            rates_hz: np.ndarray | None = None, mismatch: Mismatch | None = None) -> list[SimulationResult]:
        """Simulate ``duration_ms`` for each seed; ``rates_hz`` (B, steps) overrides the stimulus per network;
        ``mismatch`` jitters each seed's weights, bias currents and thresholds (:mod:`scpg.model.mismatch`; the
        results' connections are the mismatched ones).

        A batch is split into one group per numba thread (:func:`run_threads`); each group draws its
        synapses and inputs and simulates in its own Python thread, so that one group's setup (Python,
        which holds the GIL) overlaps another's kernel (which releases it). A network's spikes do not
        depend on its group.
        """
        run = check_run(self, network, stimulus, duration_ms, seeds, connections)
        stimulus, n_total, seeds = run.stimulus, run.n_steps, list(run.seeds)
        start, cpu_start = time.perf_counter(), time.process_time()
        if connections is None:
            check_memory(network, len(seeds), session_bytes(network, len(seeds)))   # the batch's, once
        t_check = time.perf_counter() - start     # part of the setup (it asks the OS for free memory)
        cpu_check = time.process_time() - cpu_start
        rates_row = stimulus.rate_hz_at(np.arange(n_total) * network.dt) if rates_hz is None else None
        threads = run_threads(self.kernel, len(seeds), self.threads)
        n_groups = max(threads * GROUPS_PER_THREAD, -(-len(seeds) // MAX_GROUP)) if threads > 1 else 1
        groups = np.array_split(np.arange(len(seeds)), min(len(seeds), n_groups))

        # A batch's own draws are not held: each result draws its synapses again from its seed when they are read
        # (the same arrays; 100 paper networks hold 80 MB less). Given or mismatched ones are kept.
        redraw = connections is None and mismatch is None and len(seeds) > 1

        def run_group(members: np.ndarray):
            conns = None if connections is None else [connections[i] for i in members]
            rates = None if rates_hz is None else np.asarray(rates_hz)[members]
            return self._run_group(network, n_total, [seeds[i] for i in members], conns, rates, rates_row,
                                   parallel=threads == 1, mismatch=mismatch, keep_connections=not redraw)

        if threads == 1:
            parts = [run_group(groups[0])]
        else:
            from concurrent.futures import ThreadPoolExecutor  # (and logging) only for a threaded batch

            with ThreadPoolExecutor(threads) as pool:
                parts = list(pool.map(run_group, groups))
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
        t_setup = t_check + max(p[4] for p in parts)
        # the loop's CPU: the process's over the batch, less the check's and each group's setup (its thread's)
        run_cpu = max(0.0, cpu - cpu_check - sum(p[5] for p in parts))
        timings = Timings(total_s=wall, setup_s=t_setup, run_s=wall - t_setup, run_cpu_s=run_cpu)  # the batch's
        info = self.backend_info({"kernel": self.kernel, "threads": threads})
        results = []
        for group_seeds, slices, group_connections, events, *_ in parts:
            for seed, conns, (times_ms, cells) in zip(group_seeds, group_connections, events):
                spikes = SpikeData(times_ms, cells, slices, n_total * network.dt)
                results.append(SimulationResult(spikes, network, stimulus, seed.seed, self.name, network.dt,
                                                wall / len(seeds),
                                                connections=partial(run_connections, network, seed.seed)
                                                if redraw else conns,
                                                timings=timings, info=info, batch_size=len(seeds)))
        return results

    def _run_group(self, network, n_total, seeds, connections, rates_hz, rates_row, parallel, mismatch=None,
                   keep_connections=True):
        """One group of a batch: ``(seeds, slices, connections, (times ms, cells) per network, setup wall s, setup
        CPU s of this thread)``, the connections None each unless ``keep_connections``. The session itself (its
        lowered synapses, state and buffers) is not returned: it is freed when the group ends, so that a batch holds
        one group's sessions per thread, not the whole batch's."""
        start, cpu_start = time.perf_counter(), time.thread_time()
        session = NativeSession(network, seeds, connections, self.kernel, parallel=parallel, checked=True,
                                mismatch=mismatch)
        t_setup, cpu_setup = time.perf_counter() - start, time.thread_time() - cpu_start
        events = [([], []) for _ in range(session.n_networks)]
        for first in range(0, n_total, CHUNK_STEPS):
            k = min(CHUNK_STEPS, n_total - first)
            rates = rates_hz[:, first:first + k] if rates_hz is not None else rates_row[first:first + k]
            lists = session.advance_events(k, rate_hz=np.broadcast_to(rates, (session.n_networks, k)))
            for b, (step, cell) in enumerate(lists):
                events[b][0].append(step + first)
                events[b][1].append(cell)
        spikes = []                      # each network's spike times (ms) and cells, its chunks freed as it goes
        for steps, cells in events:
            spikes.append(((np.concatenate(steps) + 1) * network.dt, np.concatenate(cells)))
            steps.clear()
            cells.clear()
        kept = session.connections if keep_connections else [None] * session.n_networks
        return session.seeds, dict(session.slices), kept, spikes, t_setup, cpu_setup


#: Groups per thread: while one thread sets a group up (Python, under the GIL), the other simulates.
GROUPS_PER_THREAD = 4
#: Fewest networks per thread group: below it, a batch runs as one group (numba's threads still apply).
MIN_GROUP = 2
#: Most networks per thread group: a group's sessions (its lowered synapses, state and buffers, ~3 MB a paper
#: network) live until the group ends, so a large batch in small groups holds only a few of them at once (100 paper
#: networks x 10 s: 410 MB peak in groups of 6, 326 MB in groups of 2, and 15 % faster: more overlap of one thread's
#: setup with the other's kernel; benchmarks/bench_memory.py).
MAX_GROUP = 2


def run_threads(kernel: str, n_networks: int, threads: int | None = None) -> int:
    """Threads a batch of ``n_networks`` runs in: ``threads``, or numba's thread count (``NUMBA_NUM_THREADS``,
    ``numba.set_num_threads``), at most one per :data:`MIN_GROUP` networks; 1 for the numpy kernel."""
    if kernel != "numba" or not jit.HAVE_NUMBA or n_networks < 2 * MIN_GROUP:
        return 1
    return max(1, min(threads or jit.thread_count(), n_networks // MIN_GROUP))
