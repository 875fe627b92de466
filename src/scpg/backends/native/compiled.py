"""The built-in engine's arrays: the shared lowering plus the exact-integration propagators.

Exact integration over one step h (the propagators of NEST's iaf_psc_exp and of
Brian 2's ``exact`` method): with P22 = exp(-h/tau_m), Ps = exp(-h/tau_s),

    V(t+h) = v_rest + (V - v_rest) P22 + i_offset R (1 - P22) + I_E P21_E - I_I P21_I
    P21_s  = tau_m tau_s / (cm (tau_s - tau_m)) (Ps - P22)     [mV / nA]
           -> h / cm * P22  when tau_s = tau_m,
    I_s(t+h) = I_s Ps + (weights arriving at t+h).

Numbering, synapse order and delays are those of :mod:`scpg.lowering`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Sequence

import numpy as np

from scpg.lowering import LoweredNetwork, lower
from scpg.model.connectivity import Connections
from scpg.model.network import Network


def propagator(tau_m: float, tau_syn: float, cm: float, h: float) -> float:
    """P21: membrane response (mV) at t+h to a unit synaptic current (nA) at t, exact."""
    p22 = math.exp(-h / tau_m)
    if abs(tau_syn - tau_m) < 1e-9 * tau_m:
        return h / cm * p22
    return tau_m * tau_syn / (cm * (tau_syn - tau_m)) * (math.exp(-h / tau_syn) - p22)


@dataclass(frozen=True)
class CompiledBatch:
    """A :class:`~scpg.lowering.LoweredNetwork` and the per-cell propagators of exact integration.

    The lowering's arrays are shared, not copied; per-cell arrays have length ``n_cells``.
    """

    lowered: LoweredNetwork
    v_rest: np.ndarray
    v_reset: np.ndarray
    v_thresh: np.ndarray
    p22: np.ndarray
    p21_e: np.ndarray
    p21_i: np.ndarray
    drive: np.ndarray
    decay_e: np.ndarray
    decay_i: np.ndarray
    seg_weight: np.ndarray        # the segment's one weight (nA), or -1 where its synapses differ
    compact_targets: np.ndarray   # the targets as uint16 where the cells fit (half the memory traffic)

    def __getattr__(self, name):  # the lowering's fields: slices, indptr, targets, seg_ptr, ...
        if name in ("lowered", "kernel_arrays"):
            raise AttributeError(name)
        return getattr(self.lowered, name)

    @cached_property
    def kernel_arrays(self) -> tuple:
        """The compiled kernel's read-only arguments, in its order (built once: a streaming loop calls it
        every control step)."""
        return (self.seg_ptr, self.seg_start, self.seg_stop, self.seg_receptor, self.seg_delay, self.seg_weight,
                self.compact_targets, self.magnitudes, self.v_rest, self.v_reset, self.v_thresh, self.p22,
                self.p21_e, self.p21_i, self.drive, self.decay_e, self.decay_i, self.refrac_steps)


def compile_lowered(low: LoweredNetwork) -> CompiledBatch:
    """Add the propagators of step ``low.dt`` to a lowered network (``math.exp`` per cell, as NEST)."""
    h = low.dt
    q = low.cell_parameters
    exp = np.vectorize(lambda x: math.exp(x), otypes=[np.float64])
    p21 = np.vectorize(lambda tm, ts, cm: propagator(tm, ts, cm, h), otypes=[np.float64])
    if not low.n_cells:
        exp = p21 = lambda *a: np.zeros(0)  # noqa: E731 - np.vectorize refuses empty input
    tau_m, cm = q["tau_m"], q["cm"]
    seg_weight = segment_weights(low)
    compact = low.targets.astype(np.uint16) if low.n_cells < 2**16 else low.targets
    return CompiledBatch(
        lowered=low, v_rest=q["v_rest"], v_reset=q["v_reset"], v_thresh=q["v_thresh"], p22=exp(-h / tau_m),
        p21_e=p21(tau_m, q["tau_syn_E"], cm), p21_i=p21(tau_m, q["tau_syn_I"], cm),
        drive=q["i_offset"] * (tau_m / cm) * (1.0 - exp(-h / tau_m)),
        decay_e=exp(-h / q["tau_syn_E"]), decay_i=exp(-h / q["tau_syn_I"]), seg_weight=seg_weight,
        compact_targets=compact)


def segment_weights(low: LoweredNetwork) -> np.ndarray:
    """Per segment: the weight magnitude (nA) all its synapses share, or -1 where they differ."""
    if not len(low.seg_start):
        return np.zeros(0)
    mags = low.magnitudes
    first = mags[low.seg_start]
    lo = np.minimum.reduceat(mags, low.seg_start) if len(mags) else first
    hi = np.maximum.reduceat(mags, low.seg_start) if len(mags) else first
    return np.where(lo == hi, first, -1.0)


def compile_batch(network: Network, connections: Sequence[Connections]) -> CompiledBatch:
    """Lower ``network`` with one :class:`Connections` per batch member and add the propagators."""
    return compile_lowered(lower(network, connections))
