"""Bursts of a population and the CPG's oscillation frequency.

A burst is an interval where the population's smoothed rate per cell stays above a
threshold (hysteresis: it starts above ``on_hz`` and ends below ``off_hz``); bursts
closer than ``merge_ms`` merge, and those with fewer spikes than ``min_fraction`` of
the population's cells are dropped. The paper's "frequency" of a population is its
bursts per second; that of CPG_AB is the bursts per second of A and B together
(docs/model.md explains why).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scpg.analysis.rates import gaussian_weights, population_rate
from scpg.model.network import HALF_CENTRE
from scpg.records import to_json


@dataclass(frozen=True)
class BurstParameters:
    """Burst detection settings (rates per cell in Hz, times in ms)."""

    sigma_ms: float = 3.0
    on_hz: float = 25.0
    off_hz: float = 8.0
    merge_ms: float = 15.0
    min_fraction: float = 0.1


@dataclass(frozen=True)
class Bursts:
    """Detected bursts: onset and offset times (ms) and spike counts."""

    onsets_ms: np.ndarray
    offsets_ms: np.ndarray
    spike_counts: np.ndarray

    def __len__(self) -> int:
        return len(self.onsets_ms)


def detect_bursts(times_ms: np.ndarray, n_cells: int, duration_ms: float,
                  params: BurstParameters = BurstParameters()) -> Bursts:
    """Bursts of one population from its spike times (ms).

    Compiled (:func:`scpg.analysis.bursts_jit.burst_intervals`) where numba is installed: a study measures
    thousands of runs, and this was half of its measuring; :func:`detect_bursts_numpy` gives the same bursts.
    """
    from scpg.jit import HAVE_NUMBA, compiled

    if not HAVE_NUMBA:   # pragma: no cover - exercised only where numba is absent
        return detect_bursts_numpy(times_ms, n_cells, duration_ms, params)
    times_ms = np.asarray(times_ms, np.float64)
    if len(times_ms) == 0:
        return Bursts(np.zeros(0), np.zeros(0), np.zeros(0, int))
    n_bins = max(1, int(np.ceil(duration_ms / 1.0)))
    weights = _smoothing_weights(params.sigma_ms)
    onsets, offsets, counts = compiled("scpg.analysis.bursts_jit", "burst_intervals")(
        np.ascontiguousarray(times_ms), int(n_cells), n_bins, 1.0, weights, float(params.on_hz),
        float(params.off_hz), float(params.merge_ms), float(max(1, params.min_fraction * n_cells)))
    return Bursts(onsets, offsets, counts)


_WEIGHTS: dict[float, np.ndarray] = {}


def _smoothing_weights(sigma_ms: float) -> np.ndarray:
    """:func:`~scpg.analysis.rates.gaussian_weights` at 1 ms bins, kept per ``sigma_ms`` (no smoothing: one weight 1)."""
    w = _WEIGHTS.get(sigma_ms)
    if w is None:
        w = gaussian_weights(sigma_ms / 1.0) if sigma_ms > 0 else np.ones(1)
        w = _WEIGHTS[sigma_ms] = np.ascontiguousarray(w)
    return w


def detect_bursts_numpy(times_ms: np.ndarray, n_cells: int, duration_ms: float,
                        params: BurstParameters = BurstParameters()) -> Bursts:
    """:func:`detect_bursts` in numpy (where numba is absent; the reference its compiled path is tested against)."""
    times_ms = np.sort(np.asarray(times_ms, float))
    empty = Bursts(np.zeros(0), np.zeros(0), np.zeros(0, int))
    if len(times_ms) == 0:
        return empty
    centres, rate = population_rate(times_ms, n_cells, duration_ms, 1.0, params.sigma_ms)
    above_on = rate >= params.on_hz
    if not above_on.any():
        return empty
    above_off = rate >= params.off_hz
    # Runs where rate >= off_hz that contain at least one sample >= on_hz.
    edges = np.diff(np.concatenate([[0], above_off.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    n_on = np.concatenate([[0], np.cumsum(above_on)])     # samples >= on_hz before each index
    keep = n_on[stops] - n_on[starts] > 0
    starts, stops = starts[keep], stops[keep]
    # Merge bursts separated by less than merge_ms: a run starts a new burst when its gap to the previous is longer.
    first = np.concatenate([[True], starts[1:] - stops[:-1] >= params.merge_ms])
    last = np.append(first[1:], True)
    onsets = starts[first].astype(float)
    offsets = stops[last].astype(float)
    counts = np.searchsorted(times_ms, offsets, side="right") - np.searchsorted(times_ms, onsets, side="left")
    # Refine onset to the first spike inside the interval (sub-bin precision of the smoothed edge).
    first = np.searchsorted(times_ms, onsets, side="left")
    ok = counts >= max(1, params.min_fraction * n_cells)
    onsets = np.where(first < len(times_ms), times_ms[np.minimum(first, len(times_ms) - 1)], onsets)
    return Bursts(onsets[ok], offsets[ok], counts[ok])


def burst_frequency_hz(bursts: Bursts, start_ms: float, stop_ms: float) -> float:
    """Bursts per second with onsets in ``[start_ms, stop_ms)``."""
    if stop_ms <= start_ms:
        return float("nan")
    n = np.count_nonzero((bursts.onsets_ms >= start_ms) & (bursts.onsets_ms < stop_ms))
    return n / ((stop_ms - start_ms) * 1e-3)


def merged_onsets(*bursts: Bursts) -> np.ndarray:
    """Sorted onsets (ms) of several populations' bursts together (CPG_AB: A and B)."""
    return np.sort(np.concatenate([b.onsets_ms for b in bursts])) if bursts else np.zeros(0)


def alternation_index(a: Bursts, b: Bursts) -> float:
    """Fraction of consecutive bursts (A and B merged by onset) that switch population, neither
    of the two overlapping any burst of the other population.

    1 for a perfect half-centre rhythm A, B, A, B; 0 when A and B burst together
    (overlapping) or one population bursts alone. NaN with fewer than two bursts.
    """
    on = np.concatenate([a.onsets_ms, b.onsets_ms])
    off = np.concatenate([a.offsets_ms, b.offsets_ms])
    label = np.concatenate([np.zeros(len(a), int), np.ones(len(b), int)])
    if len(on) < 2:
        return float("nan")
    order = np.argsort(on, kind="stable")
    on, off, label = on[order], off[order], label[order]
    # Interval overlap with any burst of the other population: on_i < off_j and on_j < off_i.
    other = label[:, None] != label[None, :]
    overlaps = np.any(other & (on[:, None] < off[None, :]) & (on[None, :] < off[:, None]), axis=1)
    good = (label[1:] != label[:-1]) & ~overlaps[1:] & ~overlaps[:-1]
    return float(np.mean(good))


def switch_frequency_hz(a: Bursts, b: Bursts, start_ms: float, stop_ms: float) -> float:
    """Clean A/B switches per second in ``[start_ms, stop_ms)``: consecutive bursts (by onset) from
    different half-centres, neither overlapping a burst of the other (as :func:`alternation_index`
    counts them). In a healthy rhythm it equals the bursts of A and B per second; A and B bursting in
    phase, or one of them tonic, switch rarely, however many bursts they make."""
    if stop_ms <= start_ms:
        return float("nan")
    keep_a = (a.onsets_ms >= start_ms) & (a.onsets_ms < stop_ms)
    keep_b = (b.onsets_ms >= start_ms) & (b.onsets_ms < stop_ms)
    on = np.concatenate([a.onsets_ms[keep_a], b.onsets_ms[keep_b]])
    off = np.concatenate([a.offsets_ms[keep_a], b.offsets_ms[keep_b]])
    label = np.concatenate([np.zeros(int(keep_a.sum()), int), np.ones(int(keep_b.sum()), int)])
    if len(on) < 2:
        return 0.0
    order = np.argsort(on, kind="stable")
    on, off, label = on[order], off[order], label[order]
    other = label[:, None] != label[None, :]
    overlaps = np.any(other & (on[:, None] < off[None, :]) & (on[None, :] < off[:, None]), axis=1)
    good = (label[1:] != label[:-1]) & ~overlaps[1:] & ~overlaps[:-1]
    return int(np.count_nonzero(good)) / ((stop_ms - start_ms) * 1e-3)


def instantaneous_frequency(onsets_ms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(t_ms, f_hz)``: 1 / interval between consecutive onsets, placed at each interval's midpoint."""
    onsets_ms = np.sort(np.asarray(onsets_ms, float))
    onsets_ms = np.concatenate([onsets_ms[:1], onsets_ms[1:][onsets_ms[1:] != onsets_ms[:-1]]])   # coincident: once
    if len(onsets_ms) < 2:
        return np.zeros(0), np.zeros(0)
    d = np.diff(onsets_ms)
    return onsets_ms[:-1] + d / 2, 1e3 / d


def windowed_frequency(onsets_ms: np.ndarray, duration_ms: float, window_ms: float = 500.0,
                       step_ms: float = 50.0) -> tuple[np.ndarray, np.ndarray]:
    """``(t_ms, f_hz)``: onsets per second in a sliding window of ``window_ms`` centred on ``t_ms``."""
    onsets_ms = np.sort(np.asarray(onsets_ms, float))
    centres = np.arange(window_ms / 2, duration_ms - window_ms / 2 + 1e-9, step_ms)
    lo = np.searchsorted(onsets_ms, centres - window_ms / 2, side="left")
    hi = np.searchsorted(onsets_ms, centres + window_ms / 2, side="left")
    return centres, (hi - lo) / (window_ms * 1e-3)


def interval_frequency_hz(onsets_ms: np.ndarray, start_ms: float, stop_ms: float) -> float:
    """1 / mean interval between consecutive onsets that both lie in ``[start_ms, stop_ms)``.

    NaN with fewer than two onsets, or when they all coincide (A and B in phase: no interval).
    """
    sel = np.sort(onsets_ms[(onsets_ms >= start_ms) & (onsets_ms < stop_ms)])
    mean = float(np.mean(np.diff(sel))) if len(sel) >= 2 else 0.0
    return 1e3 / mean if mean > 0 else float("nan")


@dataclass(frozen=True)
class RhythmCriteria:
    """When a run counts as a healthy half-centre rhythm (times in ms).

    ``min_alternation``: the alternation index must reach it; ``max_gap_ms``: the longest time
    without a switch between A and B bursts (the window's edges count as switches, so a rhythm
    that stops before the end is caught); ``max_burst_ms``: a burst longer than this is tonic firing.
    At the paper's 8-15 Hz a switch comes every 65-125 ms and a burst lasts 5-30 ms.
    """

    min_alternation: float = 0.9
    max_gap_ms: float = 400.0
    max_burst_ms: float = 250.0


@dataclass(frozen=True)
class RhythmHealth:
    """Whether CPG_AB keeps its rhythm in a window, in terms a lock-up cannot hide from.

    Attributes
    ----------
    healthy : alternation, gap, tonic and silent all within the :class:`RhythmCriteria`.
    alternation : the alternation index in the window (0 without bursts).
    longest_gap_ms : the longest time without an A/B switch, the window's edges included.
    longest_burst_ms : population -> its longest burst (ms).
    tonic : populations with a burst longer than ``max_burst_ms``; silent : those without a burst.
    """

    healthy: bool
    alternation: float
    longest_gap_ms: float
    longest_burst_ms: dict[str, float]
    tonic: tuple[str, ...]
    silent: tuple[str, ...]

    def to_json(self) -> dict:
        return to_json(self)


def rhythm_health(a: Bursts, b: Bursts, start_ms: float, stop_ms: float,
                  criteria: RhythmCriteria = RhythmCriteria(), names: tuple[str, str] = HALF_CENTRE) -> RhythmHealth:
    """Rhythm health (:class:`RhythmHealth`) of CPG_AB in ``[start_ms, stop_ms)`` from the bursts of A and B."""
    def window(x: Bursts) -> Bursts:
        keep = (x.offsets_ms > start_ms) & (x.onsets_ms < stop_ms)
        return Bursts(np.maximum(x.onsets_ms[keep], start_ms), np.minimum(x.offsets_ms[keep], stop_ms),
                      x.spike_counts[keep])

    a, b = window(a), window(b)
    on = np.concatenate([a.onsets_ms, b.onsets_ms])
    label = np.concatenate([np.zeros(len(a), int), np.ones(len(b), int)])
    order = np.argsort(on, kind="stable")
    on, label = on[order], label[order]
    switches = on[1:][label[1:] != label[:-1]]
    marks = np.concatenate([[start_ms], switches, [stop_ms]])
    gap = float(np.max(np.diff(marks)))
    pair = tuple(zip(names, (a, b)))
    longest = {name: float(np.max(x.offsets_ms - x.onsets_ms)) if len(x) else 0.0 for name, x in pair}
    tonic = tuple(name for name, d in longest.items() if d > criteria.max_burst_ms)
    silent = tuple(name for name, x in pair if len(x) == 0)
    alt = alternation_index(a, b)
    alt = 0.0 if np.isnan(alt) else alt
    healthy = (alt >= criteria.min_alternation and gap <= criteria.max_gap_ms and not tonic and not silent)
    return RhythmHealth(bool(healthy), float(alt), gap, longest, tonic, silent)
