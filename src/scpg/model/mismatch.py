"""Device mismatch: every synapse's weight, every cell's bias current and threshold off by a seeded factor.

Analog and mixed-signal neuromorphic chips do not give each cell the parameters it was asked for: weights,
bias currents and thresholds vary from transistor to transistor by some 10 % (the paper's future work
names such hardware). :class:`Mismatch` draws one factor per synapse and per cell, uniform in
``[1 - x, 1 + x]``, from the run's seed (its fourth stream beside :class:`~scpg.instantiation.RunSeeds`' three),
so that a seed gives the same mismatched network on every call.

The threshold's factor scales its distance from rest, ``v_thresh - v_rest`` (70 mV in the paper's Table 1),
the quantity the dynamics see; the zero of the voltage axis is arbitrary. Where ``v_reset == v_rest`` (Table
1), a cell whose threshold distance is ``k`` times larger behaves exactly as one with the nominal threshold
and every input current, synaptic and bias, divided by ``k`` (``u = (v - v_rest) / k`` obeys the nominal
equation; the uniform initial voltages in ``[v_reset, v_thresh)`` map onto the nominal draw). So a mismatched
network is its synapses re-weighted and one bias gain per cell (:meth:`Mismatch.draw`); an engine needs no
per-cell threshold. docs/model.md, "Device mismatch", gives the choice and what it does to the presets.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scpg.errors import ConfigError, check_number
from scpg.model.connectivity import ConnectionList, Connections
from scpg.model.network import Network

#: The spawn key of the mismatch stream: child 3 of the run seed's ``SeedSequence`` (children 0-2 are the
#: connectivity, initial voltages and input spikes of :class:`~scpg.instantiation.RunSeeds`).
MISMATCH_STREAM = 3


@dataclass(frozen=True)
class Mismatch:
    """Relative spreads (fractions, 0-0.5) of the uniform factors ``1 + U(-x, x)``: ``weight`` per synapse,
    ``i_offset`` per cell (the bias current, the paper's I_st), ``threshold`` per cell (on ``v_thresh - v_rest``)."""

    weight: float = 0.1
    i_offset: float = 0.1
    threshold: float = 0.1

    def __post_init__(self) -> None:
        for name in ("weight", "i_offset", "threshold"):
            object.__setattr__(self, name, check_number(f"mismatch.{name}", getattr(self, name), low=0.0, high=0.5))

    def draw(self, network: Network, connections: Connections, seed: int) -> tuple[Connections, np.ndarray]:
        """The run ``seed``'s mismatched synapses and per-LIF-cell bias gains (in the lowered cell order).

        Returns ``(connections with per-synapse weights, gain)``: the engine multiplies each cell's bias
        current by ``gain`` (its ``i_offset`` factor over its threshold factor); the weights onto a cell are
        divided by its threshold factor (module docstring).
        """
        lif = [p for p in network.populations if not p.is_source]
        for p in lif:
            if p.lif.v_reset != p.lif.v_rest:
                raise ConfigError(f"populations.{p.name}.parameters.v_reset = {p.lif.v_reset:g} mV differs from "
                                  f"v_rest = {p.lif.v_rest:g} mV; allowed: equal, for threshold mismatch (the "
                                  "equivalence of scpg.model.mismatch needs reset at rest)")
        rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(MISMATCH_STREAM,)))
        n_cells = sum(p.size for p in lif)
        threshold = 1.0 + rng.uniform(-self.threshold, self.threshold, n_cells)
        bias = 1.0 + rng.uniform(-self.i_offset, self.i_offset, n_cells)
        first, at = {}, 0
        for p in lif:
            first[p.name], at = at, at + p.size
        lists = []
        for c in connections:
            factor = 1.0 + rng.uniform(-self.weight, self.weight, len(c))
            weight = np.asarray(c.weight, np.float64) * factor / threshold[first[c.projection.post] + c.post]
            lists.append(ConnectionList(c.projection, c.pre, c.post, weight, np.asarray(c.delay, np.float64)))
        return Connections(connections.network, connections.seed, tuple(lists)), bias / threshold
