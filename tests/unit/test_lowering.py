"""The lowering: one numbering and one synapse order for every engine, compiled or not."""

import dataclasses

import numpy as np
import pytest

from scpg import lowering
from scpg.instantiation import build_connections
from scpg.model import paper_network
from scpg.model.connectivity import ConnectionList, Connections


def _with_zero_and_odd_values(conns: Connections) -> Connections:
    """Some zero weights (dropped by the lowering) and delays that round both ways."""
    rng = np.random.default_rng(1)
    lists = []
    for k, c in enumerate(conns):
        w = c.weight * (rng.random(len(c)) > 0.1) if k % 3 == 0 else c.weight
        d = c.delay + rng.choice([0.0, 0.49, 0.51, 1.5], len(c)) if k % 2 else c.delay
        lists.append(ConnectionList(c.projection, c.pre, c.post, w, d))
    return Connections(conns.network, conns.seed, tuple(lists))


def _with_an_empty_list(conns: Connections) -> Connections:
    """Projection 1 drew no synapse (a member of a batch may have an empty list where the others do not)."""
    empty = np.zeros(0, np.int32), np.zeros(0, np.int32), np.zeros(0), np.zeros(0)
    lists = [ConnectionList(c.projection, *empty) if k == 1 else c for k, c in enumerate(conns)]
    return Connections(conns.network, conns.seed, tuple(lists))


@pytest.mark.skipif(not lowering.HAVE_NUMBA, reason="numba not installed")
def test_the_compiled_lowering_gives_the_numpy_lowering_array_for_array(monkeypatch):
    net = paper_network(n=40)
    conns = [build_connections(net, 3), _with_zero_and_odd_values(build_connections(net, 4)),
             _with_an_empty_list(build_connections(net, 6)), build_connections(net, 5)]
    compiled = lowering.lower(net, conns)
    monkeypatch.setattr(lowering, "HAVE_NUMBA", False)
    reference = lowering.lower(net, conns)
    assert compiled.ring_size == reference.ring_size > 2    # the rounded-up delays made it longer
    assert len(compiled.targets) < sum(c.n_synapses for c in conns)   # zero weights were dropped
    for field in dataclasses.fields(reference):
        a, b = getattr(compiled, field.name), getattr(reference, field.name)
        if isinstance(b, np.ndarray):
            assert a.dtype == b.dtype and np.array_equal(a, b), field.name
