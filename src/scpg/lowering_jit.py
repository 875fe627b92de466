"""The compiled halves of :mod:`scpg.lowering` (imported on first use: lowering loads without numba;
:func:`scpg.jit.compiled` gives their ahead-of-time build where there is one)."""

from __future__ import annotations

import numpy as np

from scpg.jit import numba


@numba.njit(cache=True, nogil=True)
def sort_member(pre_local, post_local, weight, delay_ms, lengths, pre_offset, post_offset, sign,
                projection, h, n_pre, n_slots):
    """:func:`scpg.lowering._sort_member_numpy` in one compiled pass that releases the GIL (a batch's thread groups
    lower their members in parallel); the same arrays, element for element."""
    n = pre_local.shape[0]
    n_keys = n_pre * 2 * n_slots
    key = np.empty(n, np.int64)
    keep = np.empty(n, np.bool_)
    d = np.empty(n, np.int32)
    bounds = np.zeros(n_keys + 1, np.int64)
    j = 0
    for li in range(lengths.shape[0]):
        for _ in range(lengths[li]):
            w = weight[j] * sign[li]
            steps = np.rint(delay_ms[j] / h)
            d[j] = np.int32(max(1.0, steps))
            keep[j] = w != 0.0
            key[j] = ((pre_local[j] + pre_offset[li]) * 2 + (1 if w < 0 else 0)) * n_slots + d[j]
            if keep[j]:
                bounds[key[j] + 1] += 1
            j += 1
    for k in range(n_keys):
        bounds[k + 1] += bounds[k]
    m = bounds[n_keys]
    fill = bounds[:-1].copy()
    targets = np.empty(m, np.int32)
    weights = np.empty(m, np.float64)
    delays = np.empty(m, np.int32)
    proj = np.empty(m, np.int16)
    j = 0
    for li in range(lengths.shape[0]):
        for _ in range(lengths[li]):
            if keep[j]:
                at = fill[key[j]]
                fill[key[j]] += 1
                targets[at] = post_local[j] + post_offset[li]
                weights[at] = weight[j] * sign[li]
                delays[at] = d[j]
                proj[at] = projection[li]
            j += 1
    n_used = 0
    for k in range(n_keys):
        n_used += bounds[k + 1] > bounds[k]
    used = np.empty(n_used, np.int64)
    seg_ptr = np.zeros(n_pre + 1, np.int64)
    u = 0
    for k in range(n_keys):
        if bounds[k + 1] > bounds[k]:
            used[u] = k
            u += 1
            seg_ptr[k // (2 * n_slots) + 1] += 1
    for i in range(n_pre):
        seg_ptr[i + 1] += seg_ptr[i]
    return targets, weights, delays, proj, bounds, used, seg_ptr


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
