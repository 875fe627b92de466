"""A network description plus its connection lists, lowered to flat arrays.

Numbering: the LIF cells of all LIF populations first (in network order), then
the Poisson source cells. Synapses are stored by presynaptic cell (CSR), with a
signed weight (+ excitatory, - inhibitory, in nA) and a delay in whole steps.
Within a row they are grouped into *segments* of one receptor and one delay
(then in projection and target order), so that the kernel's inner loop is a
branch-free ``ring[target] += weight`` over one segment.

Exact integration over one step h (the propagators of NEST's iaf_psc_exp and of
Brian 2's ``exact`` method): with P22 = exp(-h/tau_m), Ps = exp(-h/tau_s),

    V(t+h) = v_rest + (V - v_rest) P22 + i_offset R (1 - P22) + I_E P21_E - I_I P21_I
    P21_s  = tau_m tau_s / (cm (tau_s - tau_m)) (Ps - P22)     [mV / nA]
           -> h / cm * P22  when tau_s = tau_m,
    I_s(t+h) = I_s Ps + (weights arriving at t+h).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from scpg.errors import ConfigError
from scpg.model.connectivity import Connections
from scpg.model.network import Network, Receptor


def propagator(tau_m: float, tau_syn: float, cm: float, h: float) -> float:
    """P21: membrane response (mV) at t+h to a unit synaptic current (nA) at t, exact."""
    p22 = math.exp(-h / tau_m)
    if abs(tau_syn - tau_m) < 1e-9 * tau_m:
        return h / cm * p22
    return tau_m * tau_syn / (cm * (tau_syn - tau_m)) * (math.exp(-h / tau_syn) - p22)


def refractory_steps(tau_refrac: float, dt: float) -> int:
    """Whole steps of refractoriness: ceil(tau_refrac / dt) (as sPyNNaker; NEST rounds)."""
    return int(math.ceil(tau_refrac / dt - 1e-9))


@dataclass(frozen=True)
class CompiledBatch:
    """Arrays for ``n_networks`` copies of one description with their own synapses.

    Per-cell arrays have length ``n_cells`` (LIF cells); CSR arrays are indexed by
    ``indptr[b, pre]`` into the flat ``targets``/``weights``/``delays`` of all networks.
    Segments ``seg_ptr[b, pre] .. seg_ptr[b, pre + 1]`` cover the same synapses, each
    ``seg_start..seg_stop`` with one ``seg_receptor`` (0 exc, 1 inh) and ``seg_delay``
    (steps); ``magnitudes`` are ``|weights|``.
    """

    network: Network
    n_networks: int
    n_cells: int
    n_sources: int
    slices: dict[str, tuple[int, int]]
    source_slice: tuple[int, int] | None
    v_rest: np.ndarray
    v_reset: np.ndarray
    v_thresh: np.ndarray
    p22: np.ndarray
    p21_e: np.ndarray
    p21_i: np.ndarray
    drive: np.ndarray
    decay_e: np.ndarray
    decay_i: np.ndarray
    refrac_steps: np.ndarray
    indptr: np.ndarray
    targets: np.ndarray
    weights: np.ndarray
    delays: np.ndarray
    seg_ptr: np.ndarray
    seg_start: np.ndarray
    seg_stop: np.ndarray
    seg_receptor: np.ndarray
    seg_delay: np.ndarray
    magnitudes: np.ndarray
    ring_size: int


def compile_batch(network: Network, connections: Sequence[Connections]) -> CompiledBatch:
    """Lower ``network`` and one :class:`Connections` per batch member to arrays."""
    h = network.dt
    lif = [p for p in network.populations if not p.is_source]
    src = [p for p in network.populations if p.is_source]
    slices, offset = {}, 0
    for pop in lif + src:
        slices[pop.name] = (offset, offset + pop.size)
        offset += pop.size
    n_cells = sum(p.size for p in lif)
    n_sources = sum(p.size for p in src)

    def per_cell(fn):
        return np.concatenate([np.full(p.size, fn(p.parameters), dtype=np.float64) for p in lif]) \
            if lif else np.zeros(0)

    p22 = per_cell(lambda q: math.exp(-h / q.tau_m))
    arrays = dict(
        v_rest=per_cell(lambda q: q.v_rest), v_reset=per_cell(lambda q: q.v_reset),
        v_thresh=per_cell(lambda q: q.v_thresh), p22=p22,
        p21_e=per_cell(lambda q: propagator(q.tau_m, q.tau_syn_E, q.cm, h)),
        p21_i=per_cell(lambda q: propagator(q.tau_m, q.tau_syn_I, q.cm, h)),
        drive=per_cell(lambda q: q.i_offset * q.r_m * (1.0 - math.exp(-h / q.tau_m))),
        decay_e=per_cell(lambda q: math.exp(-h / q.tau_syn_E)),
        decay_i=per_cell(lambda q: math.exp(-h / q.tau_syn_I)),
    )
    refrac = np.concatenate([np.full(p.size, refractory_steps(p.parameters.tau_refrac, h), np.int32)
                             for p in lif]) if lif else np.zeros(0, np.int32)

    n_pre = n_cells + n_sources
    for b, conns in enumerate(connections):
        if [p.label for p in conns.network.projections] != [p.label for p in network.projections]:
            raise ConfigError(f"connections[{b}] were drawn for a different network")
    max_delay = max([1] + [int(np.rint(c.delay.max() / h)) for conns in connections for c in conns if len(c)])
    n_slots = max_delay + 1                 # delay values 0..max_delay index the key
    n_keys = n_pre * 2 * n_slots           # key = (pre * 2 + receptor) * n_slots + delay
    indptr = np.zeros((len(connections), n_pre + 1), dtype=np.int64)
    seg_ptr = np.zeros((len(connections), n_pre + 1), dtype=np.int64)
    parts = {name: [] for name in ("targets", "weights", "delays", "seg_start", "seg_stop", "seg_receptor",
                                   "seg_delay")}
    base = seg_base = 0
    for b, conns in enumerate(connections):
        lists = [c for c in conns if len(c)]
        pre = _cat([c.pre.astype(np.int64) + slices[c.projection.pre][0] for c in lists], np.int64)
        post = _cat([c.post.astype(np.int32) + slices[c.projection.post][0] for c in lists], np.int32)
        w = _cat([np.asarray(c.weight, float) * (1.0 if c.projection.receptor is Receptor.EXCITATORY else -1.0)
                  for c in lists], np.float64)
        d = _cat([np.maximum(1, np.rint(c.delay / h)).astype(np.int32) for c in lists], np.int32)
        keep = w != 0.0
        if not keep.all():
            pre, post, w, d = pre[keep], post[keep], w[keep], d[keep]
        key = (pre * 2 + (w < 0)) * n_slots + d
        order, bounds = stable_counting_sort(key, n_keys)
        parts["targets"].append(post[order])
        parts["weights"].append(w[order])
        parts["delays"].append(d[order])
        indptr[b] = base + bounds[::2 * n_slots]
        used = np.nonzero(bounds[1:] > bounds[:-1])[0]          # keys holding at least one synapse
        parts["seg_start"].append(base + bounds[used])
        parts["seg_stop"].append(base + bounds[used + 1])
        parts["seg_receptor"].append(((used // n_slots) % 2).astype(np.int8))
        parts["seg_delay"].append((used % n_slots).astype(np.int32))
        seg_ptr[b] = seg_base + np.searchsorted(used // (2 * n_slots), np.arange(n_pre + 1))
        base += len(post)
        seg_base += len(used)
    dtypes = {"targets": np.int32, "weights": np.float64, "delays": np.int32, "seg_start": np.int64,
              "seg_stop": np.int64, "seg_receptor": np.int8, "seg_delay": np.int32}
    flat = {name: _cat(v, dtypes[name]) for name, v in parts.items()}
    return CompiledBatch(
        network=network, n_networks=len(connections), n_cells=n_cells, n_sources=n_sources,
        slices=slices, source_slice=(n_cells, n_pre) if n_sources else None,
        refrac_steps=refrac, indptr=indptr, seg_ptr=seg_ptr, magnitudes=np.abs(flat["weights"]),
        ring_size=max_delay + 1, **flat, **arrays,
    )


def _cat(arrays: list, dtype) -> np.ndarray:
    if len(arrays) == 1:
        return np.asarray(arrays[0]).astype(dtype, copy=False)
    return np.concatenate(arrays).astype(dtype, copy=False) if arrays else np.zeros(0, dtype)


def stable_counting_sort(keys: np.ndarray, n_keys: int) -> tuple[np.ndarray, np.ndarray]:
    """``(order, bounds)``: a stable order of ``keys`` (ints in [0, n_keys)) and the start of each key's run."""
    if HAVE_NUMBA:
        return _counting_sort(keys, n_keys)
    order = np.argsort(keys, kind="stable")
    bounds = np.zeros(n_keys + 1, np.int64)
    np.cumsum(np.bincount(keys, minlength=n_keys), out=bounds[1:])
    return order, bounds


try:
    import numba

    HAVE_NUMBA = True

    @numba.njit(cache=True)
    def _counting_sort(keys, n_keys):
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
except ImportError:  # pragma: no cover - numba is a pinned dependency
    HAVE_NUMBA = False
