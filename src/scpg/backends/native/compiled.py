"""A network description plus its connection lists, lowered to flat arrays.

Numbering: the LIF cells of all LIF populations first (in network order), then
the Poisson source cells. Synapses are stored by presynaptic cell (CSR), with a
signed weight (+ excitatory, - inhibitory, in nA) and a delay in whole steps.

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
    indptr = np.zeros((len(connections), n_pre + 1), dtype=np.int64)
    t_all, w_all, d_all = [], [], []
    base = 0
    max_delay = 1
    for b, conns in enumerate(connections):
        if [p.label for p in conns.network.projections] != [p.label for p in network.projections]:
            raise ConfigError(f"connections[{b}] were drawn for a different network")
        pre_g, post_g, w_g, d_g = [], [], [], []
        for clist in conns:
            proj = clist.projection
            keep = clist.weight != 0.0
            pre_g.append(clist.pre[keep].astype(np.int64) + slices[proj.pre][0])
            post_g.append(clist.post[keep].astype(np.int64) + slices[proj.post][0])
            sign = 1.0 if proj.receptor is Receptor.EXCITATORY else -1.0
            w_g.append(sign * clist.weight[keep])
            steps = np.maximum(1, np.rint(clist.delay[keep] / h)).astype(np.int32)
            d_g.append(steps)
        pre = np.concatenate(pre_g) if pre_g else np.zeros(0, np.int64)
        post = np.concatenate(post_g) if post_g else np.zeros(0, np.int64)
        w = np.concatenate(w_g) if w_g else np.zeros(0)
        d = np.concatenate(d_g) if d_g else np.zeros(0, np.int32)
        # Stable sort by presynaptic cell keeps projection order, then post order, within a row.
        order = np.argsort(pre, kind="stable")
        counts = np.bincount(pre, minlength=n_pre)
        indptr[b, 1:] = base + np.cumsum(counts)
        indptr[b, 0] = base
        base += len(pre)
        t_all.append(post[order].astype(np.int32))
        w_all.append(w[order])
        d_all.append(d[order])
        if len(d):
            max_delay = max(max_delay, int(d.max()))
    return CompiledBatch(
        network=network, n_networks=len(connections), n_cells=n_cells, n_sources=n_sources,
        slices=slices, source_slice=(n_cells, n_pre) if n_sources else None,
        refrac_steps=refrac, indptr=indptr,
        targets=np.concatenate(t_all) if t_all else np.zeros(0, np.int32),
        weights=np.concatenate(w_all) if w_all else np.zeros(0),
        delays=np.concatenate(d_all) if d_all else np.zeros(0, np.int32),
        ring_size=max_delay + 1, **arrays,
    )
