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

``numba`` compiles a loop over cells and synapses (networks in parallel);
``numpy`` is the vectorised reference, one sparse product per receptor and delay.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from scpg.backends.native.compiled import CompiledBatch
from scpg.jit import HAVE_NUMBA, numba


#: Synaptic currents (nA) below this are set to 0 after each step's decay (never subnormal).
FLUSH_NA = 1e-300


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
        v_int = batch.v_rest + (state.v - batch.v_rest) * batch.p22 + batch.drive \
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


if HAVE_NUMBA:

    @numba.njit(cache=True, nogil=True, inline="always")
    def _push(b, pre, slot, seg_ptr, seg_start, seg_stop, seg_receptor, seg_delay, seg_weight, targets, magnitudes,
              ring_e, ring_i):
        """Schedule cell ``pre``'s weights into their delay slots, one receptor/delay segment at a time.

        A segment whose synapses share one weight (``seg_weight >= 0``, every preset's case) adds that
        value without reading a weight per synapse; otherwise each synapse's magnitude is read.
        """
        d_ring = ring_e.shape[1]
        for g in range(seg_ptr[b, pre], seg_ptr[b, pre + 1]):
            dst = slot + seg_delay[g]  # delays < d_ring: one subtraction, no modulo
            if dst >= d_ring:
                dst -= d_ring
            row = ring_e[b, dst] if seg_receptor[g] == 0 else ring_i[b, dst]
            w = seg_weight[g]
            if w >= 0.0:
                for j in range(seg_start[g], seg_stop[g]):
                    row[targets[j]] += w
            else:
                for j in range(seg_start[g], seg_stop[g]):
                    row[targets[j]] += magnitudes[j]

    @numba.njit(cache=True, nogil=True)
    def _advance_one(b, t0, n_steps, v, i_e, i_i, refrac, ring_e, ring_i, source_spikes, out,
                     ev_step, ev_cell, ev_count,
                     seg_ptr, seg_start, seg_stop, seg_receptor, seg_delay, seg_weight, targets, magnitudes,
                     v_rest, v_reset, v_thresh, p22, p21_e, p21_i,
                     drive, decay_e, decay_i, refrac_steps):
        n = v.shape[1]
        d_ring = ring_e.shape[1]
        n_src = source_spikes.shape[2]
        vb, ieb, iib, rb = v[b], i_e[b], i_i[b], refrac[b]
        cap = ev_step.shape[1]   # spikes are also listed, in step then cell order, while they fit
        c = ev_count[b]
        for s in range(n_steps):
            t = t0 + s
            slot = t % d_ring
            re, ri, ob = ring_e[b, slot], ring_i[b, slot], out[b, s]
            for k in range(n):   # integrate and update the currents: branch-free selects, vectorised by LLVM
                v_int = v_rest[k] + (vb[k] - v_rest[k]) * p22[k] + drive[k] + ieb[k] * p21_e[k] - iib[k] * p21_i[k]
                held = rb[k] > 0
                vb[k] = v_reset[k] if held else v_int
                rb[k] -= held
                x = ieb[k] * decay_e[k] + re[k]
                ieb[k] = x if x >= FLUSH_NA else 0.0
                x = iib[k] * decay_i[k] + ri[k]
                iib[k] = x if x >= FLUSH_NA else 0.0
                re[k] = 0.0
                ri[k] = 0.0
            for k in range(n):   # threshold, reset, push
                if vb[k] >= v_thresh[k]:
                    vb[k] = v_reset[k]
                    rb[k] = refrac_steps[k]
                    ob[k] = 1
                    if c < cap:
                        ev_step[b, c] = s
                        ev_cell[b, c] = k
                    c += 1
                    _push(b, k, slot, seg_ptr, seg_start, seg_stop, seg_receptor, seg_delay, seg_weight, targets,
                          magnitudes, ring_e, ring_i)
            src = source_spikes[b, s]
            for k in range(n_src):
                if src[k]:
                    if c < cap:
                        ev_step[b, c] = s
                        ev_cell[b, c] = n + k
                    c += 1
                    _push(b, n + k, slot, seg_ptr, seg_start, seg_stop, seg_receptor, seg_delay, seg_weight, targets,
                          magnitudes, ring_e, ring_i)
        ev_count[b] = c

    @numba.njit(cache=True, parallel=True)
    def _advance_batch(t0, n_steps, v, i_e, i_i, refrac, ring_e, ring_i, source_spikes, out,
                       ev_step, ev_cell, ev_count, seg_ptr, seg_start, seg_stop, seg_receptor, seg_delay, seg_weight, targets, magnitudes,
                       v_rest, v_reset, v_thresh, p22, p21_e, p21_i,
                       drive, decay_e, decay_i, refrac_steps):
        for b in numba.prange(v.shape[0]):
            _advance_one(b, t0, n_steps, v, i_e, i_i, refrac, ring_e, ring_i, source_spikes, out,
                         ev_step, ev_cell, ev_count, seg_ptr, seg_start, seg_stop, seg_receptor, seg_delay, seg_weight, targets, magnitudes,
                         v_rest, v_reset, v_thresh, p22, p21_e, p21_i,
                         drive, decay_e, decay_i, refrac_steps)


    @numba.njit(cache=True, nogil=True)
    def _advance_serial(t0, n_steps, v, i_e, i_i, refrac, ring_e, ring_i, source_spikes, out,
                        ev_step, ev_cell, ev_count, seg_ptr, seg_start, seg_stop, seg_receptor, seg_delay, seg_weight, targets, magnitudes,
                        v_rest, v_reset, v_thresh, p22, p21_e, p21_i,
                        drive, decay_e, decay_i, refrac_steps):
        for b in range(v.shape[0]):
            _advance_one(b, t0, n_steps, v, i_e, i_i, refrac, ring_e, ring_i, source_spikes, out,
                         ev_step, ev_cell, ev_count, seg_ptr, seg_start, seg_stop, seg_receptor, seg_delay, seg_weight, targets, magnitudes,
                         v_rest, v_reset, v_thresh, p22, p21_e, p21_i,
                         drive, decay_e, decay_i, refrac_steps)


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
        b = batch.n_networks
        events = (np.zeros((b, 0), np.int32), np.zeros((b, 0), np.int32), np.zeros(b, np.int64))
    args = (state.step, out.shape[1], state.v, state.i_e, state.i_i, state.refrac, state.ring_e,
            state.ring_i, source_spikes, out, *events, *batch.kernel_arrays)
    if batch.n_networks == 1:
        _advance_one(0, *args)  # no thread pool for a single network (lower latency when streaming)
    elif parallel:
        _advance_batch(*args)
    else:
        _advance_serial(*args)
    state.step += out.shape[1]


def spike_events(chunk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(step, cell)`` of the nonzero entries of a (n_steps, cells) uint8 chunk, in step then cell order."""
    if HAVE_NUMBA:
        return _spike_events(chunk)
    step, cell = np.nonzero(chunk)
    return step.astype(np.int64), cell.astype(np.int32)


if HAVE_NUMBA:

    @numba.njit(cache=True, nogil=True)
    def _spike_events(chunk):
        n = 0
        for s in range(chunk.shape[0]):
            for k in range(chunk.shape[1]):
                n += chunk[s, k] != 0
        steps = np.empty(n, np.int64)
        cells = np.empty(n, np.int32)
        j = 0
        for s in range(chunk.shape[0]):
            for k in range(chunk.shape[1]):
                if chunk[s, k]:
                    steps[j] = s
                    cells[j] = k
                    j += 1
        return steps, cells


KERNELS = {"numpy": advance_numpy}
if HAVE_NUMBA:
    KERNELS["numba"] = advance_numba


def default_kernel() -> str:
    return "numba" if HAVE_NUMBA else "numpy"
