"""The compiled kernels of the built-in engine (:mod:`scpg.backends.native.kernels` tells what a step does).

Imported on first use, so that the engine loads without numba; :func:`scpg.jit.compiled` gives the
ahead-of-time build of :func:`advance_one` and :func:`fill_masks` where there is one (:mod:`scpg.aot`).
"""

from __future__ import annotations

import numpy as np

from scpg.backends.native.compiled import RUN_DENSE, RUN_UNIFORM
from scpg.backends.native.kernels import FLUSH_NA
from scpg.jit import numba


@numba.njit(cache=True, nogil=True, inline="always")
def push(b, pre, slot, seg_ptr, seg_receptor, seg_delay, seg_run_ptr, run_kind, run_weight, run_lo, run_offset,
          run_length, mask, targets, magnitudes, ring_e, ring_i):
    """Schedule cell ``pre``'s weights into their delay slots: per segment (receptor, delay), per run
    (:class:`~scpg.backends.native.compiled.SynapseRuns`), in synapse order."""
    d_ring = ring_e.shape[1]
    for g in range(seg_ptr[b, pre], seg_ptr[b, pre + 1]):
        dst = slot + seg_delay[g]  # delays < d_ring: one subtraction, no modulo
        if dst >= d_ring:
            dst -= d_ring
        row = ring_e[b, dst] if seg_receptor[g] == 0 else ring_i[b, dst]
        for r in range(seg_run_ptr[g], seg_run_ptr[g + 1]):
            w, a, n_k, kind = run_weight[r], run_offset[r], run_length[r], run_kind[r]
            if kind == RUN_DENSE:      # slices: indices LLVM knows are >= 0, so the loop vectorises
                lo = run_lo[r]
                cells = row[lo:lo + n_k]
                m = mask[a:a + n_k]
                for k in range(n_k):
                    cells[k] += w * m[k]
            elif kind == RUN_UNIFORM:
                for j in range(a, a + n_k):
                    row[targets[j]] += w
            else:
                for j in range(a, a + n_k):
                    row[targets[j]] += magnitudes[j]

@numba.njit(cache=True, nogil=True)
def advance_one(b, t0, n_steps, v, i_e, i_i, refrac, ring_e, ring_i, source_spikes, out,
                 ev_step, ev_cell, ev_count, seg_ptr, seg_receptor, seg_delay, seg_run_ptr, run_kind, run_weight,
                 run_lo, run_offset, run_length, mask, targets, magnitudes, block_start, block_par,
                 v_thresh, v_reset, refrac_steps, bias_gain):
    n = v.shape[1]
    n8 = n - n % 8
    d_ring = ring_e.shape[1]
    n_src = source_spikes.shape[2]
    vb, ieb, iib, rb, gb = v[b], i_e[b], i_i[b], refrac[b], bias_gain[b]
    cap = ev_step.shape[1]   # spikes are also listed, in step then cell order, while they fit
    c = ev_count[b]
    for s in range(n_steps):
        t = t0 + s
        slot = t % d_ring
        re, ri, ob = ring_e[b, slot], ring_i[b, slot], out[b, s]
        for q in range(block_start.shape[0] - 1):   # integrate, update the currents, flag threshold crossings,
            lo, hi = block_start[q], block_start[q + 1]   # block by block: constants in registers, slices
            rest, reset, p22, drive = block_par[q, 0], block_par[q, 1], block_par[q, 2], block_par[q, 3]
            p21_e, p21_i, decay_e, decay_i = block_par[q, 4], block_par[q, 5], block_par[q, 6], block_par[q, 7]
            thresh = block_par[q, 8]
            vv, ie, ii, rr, ee, jj = vb[lo:hi], ieb[lo:hi], iib[lo:hi], rb[lo:hi], re[lo:hi], ri[lo:hi]
            oo, gg = ob[lo:hi], gb[lo:hi]
            for k in range(hi - lo):   # branch-free: LLVM vectorises it (drive * 1.0 is drive: no mismatch, no change)
                v_int = rest + (vv[k] - rest) * p22 + drive * gg[k] + ie[k] * p21_e - ii[k] * p21_i
                held = rr[k] > 0
                v_new = reset if held else v_int
                vv[k] = v_new
                rr[k] -= held
                oo[k] = v_new >= thresh
                x = ie[k] * decay_e + ee[k]
                ie[k] = x if x >= FLUSH_NA else 0.0
                x = ii[k] * decay_i + jj[k]
                ii[k] = x if x >= FLUSH_NA else 0.0
            ee[:] = 0.0
            jj[:] = 0.0
        words = ob[:n8].view(np.uint64)
        for w8 in range(n8 // 8 + 1):   # reset and push the flagged cells, skipping 8 unflagged at a time
            if w8 < n8 // 8:
                if words[w8] == 0:
                    continue
                first, last = 8 * w8, 8 * w8 + 8
            else:
                first, last = n8, n
            for k in range(first, last):
                if ob[k]:
                    vb[k] = v_reset[k]
                    rb[k] = refrac_steps[k]
                    if c < cap:
                        ev_step[b, c] = s
                        ev_cell[b, c] = k
                    c += 1
                    push(b, k, slot, seg_ptr, seg_receptor, seg_delay, seg_run_ptr, run_kind, run_weight, run_lo,
                          run_offset, run_length, mask, targets, magnitudes, ring_e, ring_i)
        src = source_spikes[b, s]
        for k in range(n_src):
            if src[k]:
                if c < cap:
                    ev_step[b, c] = s
                    ev_cell[b, c] = n + k
                c += 1
                push(b, n + k, slot, seg_ptr, seg_receptor, seg_delay, seg_run_ptr, run_kind, run_weight, run_lo,
                      run_offset, run_length, mask, targets, magnitudes, ring_e, ring_i)
    ev_count[b] = c

@numba.njit(cache=True, nogil=True)
def advance_stream(t0, n_steps, v, i_e, i_i, refrac, ring_e, ring_i, uniforms, p, a0, a1, b0, b1, source_spikes,
                   out, ev_step, ev_cell, ev_count, counts_a, counts_b, seg_ptr, seg_receptor, seg_delay, seg_run_ptr,
                   run_kind, run_weight, run_lo, run_offset, run_length, mask, targets, magnitudes, block_start,
                   block_par, v_thresh, v_reset, refrac_steps, bias_gain):
    """A closed loop's chunk of one network in one call: the sources fire where ``uniforms`` (n_steps, sources)
    fall below ``p`` (the per-step probability), :func:`advance_one` runs (its spikes listed into ``ev_*``), and
    each step's spike counts of the cells ``a0:a1`` and ``b0:b1`` go into ``counts_a`` and ``counts_b`` (float64)."""
    n_src = uniforms.shape[1]
    for s in range(n_steps):
        for k in range(n_src):
            source_spikes[0, s, k] = uniforms[s, k] < p
    ev_count[0] = 0
    advance_one(0, t0, n_steps, v, i_e, i_i, refrac, ring_e, ring_i, source_spikes, out, ev_step, ev_cell,
                ev_count, seg_ptr, seg_receptor, seg_delay, seg_run_ptr, run_kind, run_weight, run_lo,
                run_offset, run_length, mask, targets, magnitudes, block_start, block_par,
                v_thresh, v_reset, refrac_steps, bias_gain)
    for s in range(n_steps):
        ob = out[0, s]
        c = 0
        for k in range(a0, a1):
            c += ob[k]
        counts_a[s] = c
        c = 0
        for k in range(b0, b1):
            c += ob[k]
        counts_b[s] = c


@numba.njit(cache=True, parallel=True)
def advance_batch(t0, n_steps, v, i_e, i_i, refrac, ring_e, ring_i, source_spikes, out, ev_step, ev_cell,
                   ev_count, seg_ptr, seg_receptor, seg_delay, seg_run_ptr, run_kind, run_weight, run_lo,
                   run_offset, run_length, mask, targets, magnitudes, block_start, block_par,
                   v_thresh, v_reset, refrac_steps, bias_gain):
    for b in numba.prange(v.shape[0]):
        advance_one(b, t0, n_steps, v, i_e, i_i, refrac, ring_e, ring_i, source_spikes, out, ev_step, ev_cell,
                     ev_count, seg_ptr, seg_receptor, seg_delay, seg_run_ptr, run_kind, run_weight, run_lo,
                     run_offset, run_length, mask, targets, magnitudes, block_start, block_par,
                     v_thresh, v_reset, refrac_steps, bias_gain)

@numba.njit(cache=True, nogil=True)
def advance_serial(t0, n_steps, v, i_e, i_i, refrac, ring_e, ring_i, source_spikes, out, ev_step, ev_cell,
                    ev_count, seg_ptr, seg_receptor, seg_delay, seg_run_ptr, run_kind, run_weight, run_lo,
                    run_offset, run_length, mask, targets, magnitudes, block_start, block_par,
                   v_thresh, v_reset, refrac_steps, bias_gain):
    for b in range(v.shape[0]):
        advance_one(b, t0, n_steps, v, i_e, i_i, refrac, ring_e, ring_i, source_spikes, out, ev_step, ev_cell,
                     ev_count, seg_ptr, seg_receptor, seg_delay, seg_run_ptr, run_kind, run_weight, run_lo,
                     run_offset, run_length, mask, targets, magnitudes, block_start, block_par,
                     v_thresh, v_reset, refrac_steps, bias_gain)


@numba.njit(cache=True, nogil=True)
def fill_masks(first, length, lo, mask_offset, dense, targets, mask):
    for r in range(len(first)):
        if dense[r]:
            for j in range(first[r], first[r] + length[r]):
                mask[mask_offset[r] + targets[j] - lo[r]] = 1
