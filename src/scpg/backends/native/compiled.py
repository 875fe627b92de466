"""The built-in engine's arrays: the shared lowering plus the exact-integration propagators.

Exact integration over one step h (the propagators of NEST's iaf_psc_exp and of
Brian 2's ``exact`` method): with P22 = exp(-h/tau_m), Ps = exp(-h/tau_s),

    V(t+h) = v_rest + (V - v_rest) P22 + i_offset R (1 - P22) + I_E P21_E - I_I P21_I
    P21_s  = tau_m tau_s / (cm (tau_s - tau_m)) (Ps - P22)     [mV / nA]
           -> h / cm * P22  when tau_s = tau_m,
    I_s(t+h) = I_s Ps + (weights arriving at t+h).

Numbering, synapse order and delays are those of :mod:`scpg.lowering`.

For the compiled kernel two more layouts are derived (same values, same order of
additions, so the same spikes):

* cell *blocks*: runs of consecutive cells with one parameter set (a population), so the
  neuron loop reads its constants once per block and streams only the state;
* synapse *runs*: a segment (one row, receptor and delay) split where the weight changes
  or the targets stop rising. A run whose targets are dense in the cells they span is
  scattered as a masked add over that span (``ring[lo + k] += w * mask[k]``, vectorised;
  adding ``w * 0 = 0.0`` leaves a value unchanged), a sparse one target by target.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple, Sequence

import numpy as np

from scpg.errors import ConfigError
from scpg.jit import HAVE_NUMBA, compiled
from scpg.lowering import LoweredNetwork, lower
from scpg.model.connectivity import Connections
from scpg.model.network import Network
from scpg.model.parameters import propagator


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
    compact_targets: np.ndarray   # the targets as uint16 where the cells fit (half the memory traffic)
    bias_gain: np.ndarray         # (B, n_cells) factor on each cell's bias current (1: none; scpg.model.mismatch)

    def __getattr__(self, name):  # the lowering's fields: slices, indptr, targets, seg_ptr, ...
        if name in ("lowered", "kernel_arrays"):
            raise AttributeError(name)
        value = getattr(self.lowered, name)
        object.__setattr__(self, name, value)   # kept (the lowering is frozen): a streaming loop asks every step
        return value

    @cached_property
    def kernel_arrays(self) -> "KernelArrays":
        """The compiled kernel's read-only arguments, by name (built once: a streaming loop calls it
        every control step)."""
        runs = synapse_runs(self)
        blocks = cell_blocks(self)
        return KernelArrays(seg_ptr=self.seg_ptr, seg_receptor=self.seg_receptor, seg_delay=self.seg_delay,
                            seg_run_ptr=runs.seg_run_ptr, run_kind=runs.kind, run_weight=runs.weight,
                            run_lo=runs.lo, run_offset=runs.offset, run_length=runs.length, mask=runs.mask,
                            targets=self.compact_targets, magnitudes=self.magnitudes, block_start=blocks.start,
                            block_par=blocks.parameters, v_thresh=self.v_thresh, v_reset=self.v_reset,
                            refrac_steps=self.refrac_steps, bias_gain=self.bias_gain)


class KernelArrays(NamedTuple):
    """The compiled kernel's read-only arguments. The kernel takes them positionally after
    :class:`~scpg.backends.native.kernels.KernelStep` (numba compiles plain arrays), so the field
    order is the kernel's parameter order; a test checks the names against the kernel's signature."""

    seg_ptr: np.ndarray        # (B, n_pre + 1) segments of each presynaptic row
    seg_receptor: np.ndarray   # receptor of each segment (0 excitatory, 1 inhibitory)
    seg_delay: np.ndarray      # delay of each segment, steps
    seg_run_ptr: np.ndarray    # runs of each segment
    run_kind: np.ndarray       # dense (masked add over a span) or sparse (target by target)
    run_weight: np.ndarray     # |w| of each run, nA
    run_lo: np.ndarray         # first target cell of a dense run
    run_offset: np.ndarray     # where a run's targets (or mask) start
    run_length: np.ndarray     # targets (sparse) or span (dense) of each run
    mask: np.ndarray           # dense runs' 0/1 masks
    targets: np.ndarray        # sparse runs' target cells (uint16 where they fit)
    magnitudes: np.ndarray     # |w| per synapse, nA
    block_start: np.ndarray    # cell blocks sharing integration constants
    block_par: np.ndarray      # (n_blocks, len(BLOCK_COLUMNS)) the blocks' constants
    v_thresh: np.ndarray       # per cell, mV
    v_reset: np.ndarray        # per cell, mV
    refrac_steps: np.ndarray   # per cell, steps
    bias_gain: np.ndarray      # (B, n_cells) factor on each cell's bias drive


#: Columns of :attr:`CellBlocks.parameters`, in the kernel's order.
BLOCK_COLUMNS = ("v_rest", "v_reset", "p22", "drive", "p21_e", "p21_i", "decay_e", "decay_i", "v_thresh")


@dataclass(frozen=True)
class CellBlocks:
    """Runs of consecutive cells that share their integration constants: cells ``start[k]:start[k + 1]``
    use row ``k`` (the threshold, reset and refractory period stay per cell)."""

    start: np.ndarray            # (n_blocks + 1,) int64
    parameters: np.ndarray       # (n_blocks, len(BLOCK_COLUMNS)) float64: mV, mV/nA, decay factors


def cell_blocks(batch: CompiledBatch) -> CellBlocks:
    """Split the cells where any column of :data:`BLOCK_COLUMNS` changes."""
    table = np.stack([getattr(batch, name) for name in BLOCK_COLUMNS], axis=1) if batch.n_cells \
        else np.zeros((0, len(BLOCK_COLUMNS)))
    change = np.any(table[1:] != table[:-1], axis=1)
    first = np.concatenate([[0], 1 + np.nonzero(change)[0]]) if batch.n_cells else np.zeros(0, np.int64)
    return CellBlocks(start=np.append(first, batch.n_cells).astype(np.int64),
                      parameters=np.ascontiguousarray(table[first]))


#: A run is scattered densely when its synapses are at least this fraction of the cells it spans
#: (the mask costs one byte per spanned cell: at most 4 per synapse; a masked add per cell is several
#: times cheaper than a scattered add per synapse).
DENSE_MIN_DENSITY = 0.25
#: Runs of one weight shorter than this (synapses) are merged with their short neighbours into a run
#: that reads each synapse's weight (segments of per-synapse weights).
MIN_RUN = 8
#: :attr:`SynapseRuns.kind` values.
RUN_DENSE, RUN_UNIFORM, RUN_WEIGHTED = 0, 1, 2


@dataclass(frozen=True)
class SynapseRuns:
    """Each segment's synapses as runs (segment ``g``: runs ``seg_run_ptr[g]:seg_run_ptr[g + 1]``).

    ``RUN_DENSE``: cells ``lo .. lo + length`` get ``weight * mask[offset + k]``; ``RUN_UNIFORM``: synapses
    ``offset .. offset + length`` get ``weight``; ``RUN_WEIGHTED``: they get their own magnitude.
    """

    seg_run_ptr: np.ndarray   # (n_segments + 1,) int64
    kind: np.ndarray          # int8
    weight: np.ndarray        # nA (magnitude)
    lo: np.ndarray            # int64: first target cell (dense runs)
    offset: np.ndarray        # int64: into ``mask`` (dense) or into the synapse arrays
    length: np.ndarray        # int64: cells spanned (dense) or synapses
    mask: np.ndarray          # uint8, 1 where a spanned cell is a target


def synapse_runs(batch: CompiledBatch) -> SynapseRuns:
    """Split every segment into runs and choose each run's layout (module docstring)."""
    tg = batch.targets
    mags = batch.magnitudes
    n_syn = len(tg)
    seg_start = batch.seg_start
    if not n_syn:
        z = np.zeros(0, np.int64)
        return SynapseRuns(np.zeros(len(seg_start) + 1, np.int64), np.zeros(0, np.int8), np.zeros(0), z, z, z,
                           np.zeros(0, np.uint8))
    brk = np.ones(n_syn, bool)
    brk[1:] = (mags[1:] != mags[:-1]) | (tg[1:] <= tg[:-1])
    brk[seg_start] = True
    first = np.nonzero(brk)[0]
    length = np.diff(np.append(first, n_syn))
    short = length < MIN_RUN
    # a short run directly after a short run of its own segment joins it (one weighted run)
    joins = np.zeros(len(first), bool)
    joins[1:] = short[1:] & short[:-1]
    joins[np.searchsorted(first, seg_start)] = False
    keep = ~joins
    first, short = first[keep], short[keep]
    length = np.diff(np.append(first, n_syn))
    last = first + length - 1
    lo = tg[first].astype(np.int64)
    span = tg[last].astype(np.int64) + 1 - lo
    dense = ~short & (length >= DENSE_MIN_DENSITY * span)
    kind = np.where(short, RUN_WEIGHTED, np.where(dense, RUN_DENSE, RUN_UNIFORM)).astype(np.int8)
    mask_len = np.where(dense, span, 0)
    mask_offset = np.concatenate([[0], np.cumsum(mask_len)[:-1]]) if len(first) else np.zeros(0, np.int64)
    mask = np.zeros(int(mask_len.sum()), np.uint8)
    _fill_masks(first, length, lo, mask_offset, dense, tg, mask)
    return SynapseRuns(
        seg_run_ptr=np.searchsorted(first, np.append(seg_start, n_syn)).astype(np.int64), kind=kind,
        weight=mags[first].copy(), lo=lo, offset=np.where(dense, mask_offset, first).astype(np.int64),
        length=np.where(dense, span, length).astype(np.int64), mask=mask)


def _fill_masks(first, length, lo, mask_offset, dense, targets, mask):
    """Set ``mask[mask_offset[r] + target - lo[r]] = 1`` for every synapse of every dense run ``r``."""
    if HAVE_NUMBA:
        return compiled("scpg.backends.native.kernels_jit", "fill_masks")(first, length, lo, mask_offset, dense,
                                                                         targets, mask)
    for r in np.nonzero(dense)[0]:  # pragma: no cover - without numba there is no compiled kernel to use it
        mask[mask_offset[r] + targets[first[r]:first[r] + length[r]] - lo[r]] = 1


def compile_lowered(low: LoweredNetwork, bias_gain: np.ndarray | None = None) -> CompiledBatch:
    """Add the propagators of step ``low.dt`` to a lowered network (``math.exp`` per cell, as NEST).

    ``bias_gain`` (B, n_cells): a factor on each member's cells' bias current (device mismatch,
    :class:`~scpg.model.mismatch.Mismatch`); ones by default, which leave every spike as it is."""
    h = low.dt
    q = low.cell_parameters
    exp = np.vectorize(lambda x: math.exp(x), otypes=[np.float64])
    p21 = np.vectorize(lambda tm, ts, cm: propagator(tm, ts, cm, h), otypes=[np.float64])
    if not low.n_cells:
        exp = p21 = lambda *a: np.zeros(0)  # noqa: E731 - np.vectorize refuses empty input
    tau_m, cm = q["tau_m"], q["cm"]
    compact = low.targets.astype(np.uint16) if low.n_cells < 2**16 else low.targets
    return CompiledBatch(
        lowered=low, v_rest=q["v_rest"], v_reset=q["v_reset"], v_thresh=q["v_thresh"], p22=exp(-h / tau_m),
        p21_e=p21(tau_m, q["tau_syn_E"], cm), p21_i=p21(tau_m, q["tau_syn_I"], cm),
        drive=q["i_offset"] * (tau_m / cm) * (1.0 - exp(-h / tau_m)),
        decay_e=exp(-h / q["tau_syn_E"]), decay_i=exp(-h / q["tau_syn_I"]),
        compact_targets=compact, bias_gain=_bias_gain(low, bias_gain))


def _bias_gain(low: LoweredNetwork, gain: np.ndarray | None) -> np.ndarray:
    shape = (low.n_networks, low.n_cells)
    if gain is None:
        return np.ones(shape)
    gain = np.ascontiguousarray(gain, dtype=np.float64)
    if gain.shape != shape or not np.all(np.isfinite(gain)) or np.any(gain < 0):
        raise ConfigError(f"bias_gain has shape {gain.shape}; allowed: {shape} of finite factors >= 0")
    return gain


def compile_batch(network: Network, connections: Sequence[Connections],
                  bias_gain: np.ndarray | None = None) -> CompiledBatch:
    """Lower ``network`` with one :class:`Connections` per batch member and add the propagators
    (``bias_gain``: :func:`compile_lowered`)."""
    return compile_lowered(lower(network, connections), bias_gain)
