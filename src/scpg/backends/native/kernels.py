"""The engine's step: advance the state of a batch of networks by ``n_steps``.

Two interchangeable kernels with the same arithmetic and the same order of
operations inside a step (that of NEST's ``iaf_psc_exp`` and of Brian 2's
schedule groups -> thresholds -> synapses -> resets):

1. refractory cells count down with V held at v_reset; the others integrate V
   exactly over the step with the synaptic currents of the step's start;
2. the currents decay and take the weights arriving in this step (ring buffer); a current
   below :data:`FLUSH_NA` becomes 0 (without it, a current with no input decays into the
   subnormal range and stays there, x * decay rounding back to x, and every later step pays
   the CPU's subnormal penalty; at 1e-300 nA its effect on V is far below one ulp, so spikes
   are bit-identical);
3. cells with V >= v_thresh spike, are reset, start the refractory countdown,
   and schedule their weights ``delay`` steps ahead; then the Poisson sources do.

``numba`` compiles a loop over cells and synapses (networks in parallel): the neurons block
by block of shared constants, the synapses run by run (dense runs as a masked add over the
cells they span; see :mod:`scpg.backends.native.compiled`), in the same order of additions;
``numpy`` is the vectorised reference, one sparse product per receptor and delay.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from scpg.backends.native.compiled import CompiledBatch
from scpg.jit import HAVE_NUMBA, compiled, thread_count

_JIT = "scpg.backends.native.kernels_jit"

#: Synaptic currents (nA) below this are set to 0 after each step's decay (never subnormal).
FLUSH_NA = 1e-300


class KernelStep(NamedTuple):
    """The compiled kernel's per-call arguments (the state it advances), in its parameter order,
    followed by :class:`~scpg.backends.native.compiled.KernelArrays`."""

    t0: int                     # the first step of this call
    n_steps: int
    v: np.ndarray               # (B, cells) mV
    i_e: np.ndarray             # (B, cells) nA
    i_i: np.ndarray             # (B, cells) nA
    refrac: np.ndarray          # (B, cells) steps left
    ring_e: np.ndarray          # (B, slots, cells) nA arriving per future step
    ring_i: np.ndarray
    source_spikes: np.ndarray   # (B, n_steps, sources) uint8
    out: np.ndarray             # (B, n_steps, cells + sources) uint8, written
    ev_step: np.ndarray         # (B, cap) event list, written
    ev_cell: np.ndarray
    ev_count: np.ndarray        # (B,) events found (may exceed cap)


@dataclass
class EngineState:
    """Mutable state of a batch: membrane (mV), currents (nA), countdowns, ring buffers, step."""

    v: np.ndarray          # (B, N) mV
    i_e: np.ndarray        # (B, N) nA
    i_i: np.ndarray        # (B, N) nA
    refrac: np.ndarray     # (B, N) steps left
    ring_e: np.ndarray     # (B, D, N) nA arriving per slot
    ring_i: np.ndarray     # (B, D, N)
    step: int = 0
    sparse: dict = field(default_factory=dict)   # the numpy kernel's matrices per delay, built on first use

    @classmethod
    def initial(cls, batch: CompiledBatch, v0: np.ndarray) -> "EngineState":
        b, n, d = batch.n_networks, batch.n_cells, batch.ring_size
        return cls(v=np.array(v0, dtype=np.float64), i_e=np.zeros((b, n)), i_i=np.zeros((b, n)),
                   refrac=np.zeros((b, n), np.int32), ring_e=np.zeros((b, d, n)), ring_i=np.zeros((b, d, n)))


def advance_numpy(batch: CompiledBatch, state: EngineState, source_spikes: np.ndarray,
                  out: np.ndarray, events=None) -> None:
    """Reference kernel. ``source_spikes`` (B, n_steps, S) and ``out`` (B, n_steps, N) are uint8.

    It lists no events: ``events``, if given, is left with a count of -1 (read ``out``).
    """
    if events is not None:
        events[2][:] = -1
    if not state.sparse:
        state.sparse.update(_sparse_by_delay(batch))
    mats = state.sparse
    n_steps = out.shape[1]
    n_b, n = batch.n_networks, batch.n_cells
    d_ring = batch.ring_size
    for s in range(n_steps):
        t = state.step + s
        slot = t % d_ring
        refr = state.refrac > 0
        v_int = batch.v_rest + (state.v - batch.v_rest) * batch.p22 + batch.drive * batch.bias_gain \
            + state.i_e * batch.p21_e - state.i_i * batch.p21_i
        state.v = np.where(refr, batch.v_reset, v_int)
        state.refrac = np.where(refr, state.refrac - 1, state.refrac)
        state.i_e = state.i_e * batch.decay_e + state.ring_e[:, slot]
        state.i_i = state.i_i * batch.decay_i + state.ring_i[:, slot]
        state.i_e[state.i_e < FLUSH_NA] = 0.0
        state.i_i[state.i_i < FLUSH_NA] = 0.0
        state.ring_e[:, slot] = 0.0
        state.ring_i[:, slot] = 0.0
        fired = state.v >= batch.v_thresh
        state.v = np.where(fired, batch.v_reset, state.v)
        state.refrac = np.where(fired, batch.refrac_steps, state.refrac)
        out[:, s] = fired
        pre = np.concatenate([fired, source_spikes[:, s].astype(bool)], axis=1).reshape(-1).astype(np.float64)
        if not pre.any():
            continue
        for delay, (w_e, w_i) in mats.items():
            dst = (t + delay) % d_ring
            state.ring_e[:, dst] += (w_e @ pre).reshape(n_b, n)
            state.ring_i[:, dst] += (w_i @ pre).reshape(n_b, n)
    state.step += n_steps


def _sparse_by_delay(batch: CompiledBatch) -> dict:
    """Block-diagonal (B*N, B*n_pre) matrices per delay: excitatory and inhibitory weights (nA)."""
    import scipy.sparse as sp

    n_pre = batch.n_cells + batch.n_sources
    counts = np.diff(batch.indptr, axis=1)
    pre_local = np.concatenate([np.repeat(np.arange(n_pre), counts[b]) for b in range(batch.n_networks)]) \
        if batch.n_networks else np.zeros(0, np.int64)
    net = np.concatenate([np.full(counts[b].sum(), b) for b in range(batch.n_networks)]) \
        if batch.n_networks else np.zeros(0, np.int64)
    flat = slice(batch.indptr[0, 0], batch.indptr[-1, -1]) if batch.n_networks else slice(0, 0)
    rows = net * batch.n_cells + batch.targets[flat]
    cols = net * n_pre + pre_local
    w, d = batch.weights[flat], batch.delays[flat]
    shape = (batch.n_networks * batch.n_cells, batch.n_networks * n_pre)
    mats = {}
    for delay in np.unique(d):
        sel = d == delay
        exc = sel & (w > 0)
        inh = sel & (w < 0)
        mats[int(delay)] = (sp.csr_matrix((w[exc], (rows[exc], cols[exc])), shape=shape),
                            sp.csr_matrix((-w[inh], (rows[inh], cols[inh])), shape=shape))
    return mats


def advance_numba(batch: CompiledBatch, state: EngineState, source_spikes: np.ndarray,
                  out: np.ndarray, events: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
                  parallel: bool = True) -> None:
    """Compiled kernel; networks of the batch run in parallel threads (``NUMBA_NUM_THREADS``), or one
    after the other in the calling thread with the GIL released (``parallel=False``: what a caller that
    runs several batches in its own threads uses, since numba's thread pool must not be entered twice).

    ``events``: ``(step (B, cap), cell (B, cap), count (B,))`` int arrays that the kernel also fills with
    the spikes of cells and sources, in step then cell order (``count`` may exceed ``cap``: then the
    list is incomplete and the caller reads ``out`` instead).
    """
    if events is None:
        b = state.v.shape[0]
        events = (np.zeros((b, 0), np.int32), np.zeros((b, 0), np.int32), np.zeros(b, np.int64))
    step = KernelStep(t0=state.step, n_steps=out.shape[1], v=state.v, i_e=state.i_e, i_i=state.i_i,
                      refrac=state.refrac, ring_e=state.ring_e, ring_i=state.ring_i, source_spikes=source_spikes,
                      out=out, ev_step=events[0], ev_cell=events[1], ev_count=events[2])
    args = (*step, *batch.kernel_arrays)
    n_networks = state.v.shape[0]
    if n_networks == 1:   # no thread pool for a single network (lower latency when streaming)
        compiled(_JIT, "advance_one")(0, *args)
    elif not parallel:    # the caller's threads: the GIL released (the ahead-of-time build holds it)
        compiled(_JIT, "advance_serial")(*args)
    elif thread_count() > 1:
        compiled(_JIT, "advance_batch")(*args)
    else:                 # one thread (a study's worker): one network after the other, as advance_serial does
        one = compiled(_JIT, "advance_one")
        for b in range(n_networks):
            one(b, *args)
    state.step += out.shape[1]


KERNELS = {"numpy": advance_numpy}
if HAVE_NUMBA:
    KERNELS["numba"] = advance_numba


def default_kernel() -> str:
    return "numba" if HAVE_NUMBA else "numpy"
