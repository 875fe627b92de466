"""The compiled halves of :mod:`scpg.lowering` (imported on first use: lowering loads without numba;
:func:`scpg.jit.compiled` gives their ahead-of-time build where there is one)."""

from __future__ import annotations

import numpy as np

from scpg.jit import numba


@numba.njit(cache=True, nogil=True)
def sort_batch(pre_local, post_local, weight, delay_ms, lengths, pre_offset, post_offset, sign, projection,
               h, n_pre, n_slots):
    """Every batch member's synapses in the lowered order, in one compiled pass (``lengths``: (B, lists)
    synapses of member ``b``'s list ``k``, its synapses concatenated member by member, list by list).

    Per member the arithmetic of :func:`scpg.lowering._sort_member_numpy`, written straight into the batch's flat arrays:
    ``(targets, weights, delays, projection, indptr, seg_ptr, seg_start, seg_stop, seg_receptor, seg_delay)``
    as :func:`scpg.lowering.lower` assembles them from the members (tested equal)."""
    n_members, n_lists = lengths.shape
    n_keys = n_pre * 2 * n_slots
    n_all = pre_local.shape[0]
    key = np.empty(n_all, np.int64)
    d = np.empty(n_all, np.int32)
    kept = np.empty(n_all, np.bool_)
    targets = np.empty(n_all, np.int32)
    weights = np.empty(n_all, np.float64)
    delays = np.empty(n_all, np.int32)
    proj = np.empty(n_all, np.int16)
    indptr = np.zeros((n_members, n_pre + 1), np.int64)
    seg_ptr = np.zeros((n_members, n_pre + 1), np.int64)
    seg_start = np.empty(n_all, np.int64)
    seg_stop = np.empty(n_all, np.int64)
    seg_receptor = np.empty(n_all, np.int8)
    seg_delay = np.empty(n_all, np.int32)
    bounds = np.zeros(n_keys + 1, np.int64)
    fill = np.empty(n_keys, np.int64)
    j0 = 0           # the member's first input synapse
    base = 0         # synapses (kept) of the members before
    seg_base = 0     # segments of the members before
    for b in range(n_members):
        bounds[:] = 0
        j = j0
        for li in range(n_lists):
            for _ in range(lengths[b, li]):
                w = weight[j] * sign[li]
                steps = np.rint(delay_ms[j] / h)
                d[j] = np.int32(max(1.0, steps))
                kept[j] = w != 0.0
                key[j] = ((pre_local[j] + pre_offset[li]) * 2 + (1 if w < 0 else 0)) * n_slots + d[j]
                if kept[j]:
                    bounds[key[j] + 1] += 1
                j += 1
        for k in range(n_keys):
            bounds[k + 1] += bounds[k]
        for k in range(n_keys):
            fill[k] = base + bounds[k]
        j = j0
        for li in range(n_lists):
            for _ in range(lengths[b, li]):
                if kept[j]:
                    at = fill[key[j]]
                    fill[key[j]] += 1
                    targets[at] = post_local[j] + post_offset[li]
                    weights[at] = weight[j] * sign[li]
                    delays[at] = d[j]
                    proj[at] = projection[li]
                j += 1
        j0 = j
        for i in range(n_pre + 1):
            indptr[b, i] = base + bounds[i * 2 * n_slots]
        u = seg_base
        for k in range(n_keys):
            if bounds[k + 1] > bounds[k]:
                seg_start[u] = base + bounds[k]
                seg_stop[u] = base + bounds[k + 1]
                seg_receptor[u] = (k // n_slots) % 2
                seg_delay[u] = k % n_slots
                seg_ptr[b, k // (2 * n_slots) + 1] += 1
                u += 1
        seg_ptr[b, 0] = seg_base
        for i in range(n_pre):
            seg_ptr[b, i + 1] += seg_ptr[b, i]
        base += bounds[n_keys]
        seg_base = u
    return (targets[:base].copy(), weights[:base].copy(), delays[:base].copy(), proj[:base].copy(), indptr, seg_ptr,
            seg_start[:seg_base].copy(), seg_stop[:seg_base].copy(), seg_receptor[:seg_base].copy(),
            seg_delay[:seg_base].copy())


@numba.njit(cache=True, nogil=True)
def counting_sort(keys, n_keys):
    bounds = np.zeros(n_keys + 1, np.int64)
    for k in keys:
        bounds[k + 1] += 1
    for i in range(n_keys):
        bounds[i + 1] += bounds[i]
    fill = bounds[:-1].copy()
    order = np.empty(len(keys), np.int64)
    for j in range(len(keys)):
        order[fill[keys[j]]] = j
        fill[keys[j]] += 1
    return order, bounds

@numba.njit(cache=True, nogil=True)
def spike_events(chunk):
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
