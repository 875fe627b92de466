"""The compiled half of :func:`scpg.analysis.bursts.detect_bursts` (imported on first use: the analysis loads
without numba; :func:`scpg.jit.compiled` gives its ahead-of-time build where there is one)."""

from __future__ import annotations

import numpy as np

from scpg.jit import numba


@numba.njit(cache=True, nogil=True)
def burst_intervals(times_ms, n_cells, n_bins, bin_ms, weights, on_hz, off_hz, merge_ms, min_count):
    """``(onsets_ms, offsets_ms, spike_counts)`` of one population's bursts from its spike times (ms).

    The numpy path of :func:`~scpg.analysis.bursts.detect_bursts` in one pass, operation for operation:
    the binned rate per cell (Hz), its Gaussian smoothing with ``weights`` (half the normalised kernel,
    centre first) in ndimage's order of additions, the hysteresis runs, the merge of runs closer than
    ``merge_ms``, the spike counts and the onsets moved to each burst's first spike. Tested equal.
    """
    n_t = times_ms.shape[0]
    t = times_ms
    for k in range(1, n_t):      # a run's spikes come in time order: sorted only when they are not
        if times_ms[k] < times_ms[k - 1]:
            t = np.sort(times_ms)
            break
    counts = np.zeros(n_bins, np.float64)
    for k in range(n_t):
        b = np.int64(t[k] / bin_ms) - (1 if t[k] % bin_ms == 0 else 0)
        b = min(max(b, 0), n_bins - 1)
        counts[b] += 1.0
    scale = bin_ms * 1e-3
    cells = max(n_cells, 1)
    radius = weights.shape[0] - 1
    x = np.zeros(n_bins + 2 * radius, np.float64)     # the rate per cell (Hz), zeros beyond the ends
    near = np.zeros(n_bins + 2 * radius + 1, np.int64)   # bins holding spikes, cumulated: a silent window is 0.0
    for i in range(n_bins):
        x[radius + i] = counts[i] / cells / scale
        near[radius + i + 1] = near[radius + i] + (1 if counts[i] > 0 else 0)
    for i in range(radius + n_bins, n_bins + 2 * radius):
        near[i + 1] = near[i]
    rate = np.zeros(n_bins, np.float64)
    for i in range(n_bins):
        if near[i + 2 * radius + 1] == near[i]:
            continue
        c = radius + i
        acc = x[c] * weights[0]
        for j in range(radius, 0, -1):
            acc += (x[c - j] + x[c + j]) * weights[j]
        rate[i] = acc
    # Runs where rate >= off_hz holding a sample >= on_hz, merged across gaps shorter than merge_ms.
    starts = np.empty(n_bins, np.int64)
    stops = np.empty(n_bins, np.int64)
    n_runs = 0
    i = 0
    while i < n_bins:
        if rate[i] >= off_hz:
            j, on = i, False
            while j < n_bins and rate[j] >= off_hz:
                on = on or rate[j] >= on_hz
                j += 1
            if on:
                starts[n_runs] = i
                stops[n_runs] = j
                n_runs += 1
            i = j
        else:
            i += 1
    onsets = np.empty(n_runs, np.float64)
    offsets = np.empty(n_runs, np.float64)
    spikes = np.empty(n_runs, np.int64)
    n_out = 0
    r = 0
    while r < n_runs:
        s = r
        while r + 1 < n_runs and not (starts[r + 1] - stops[r] >= merge_ms):
            r += 1
        onset, offset = float(starts[s]), float(stops[r])
        first = np.searchsorted(t, onset, side="left")
        count = np.searchsorted(t, offset, side="right") - first
        if count >= min_count:
            onsets[n_out] = t[first] if first < n_t else onset
            offsets[n_out] = offset
            spikes[n_out] = count
            n_out += 1
        r += 1
    return onsets[:n_out].copy(), offsets[:n_out].copy(), spikes[:n_out].copy()
