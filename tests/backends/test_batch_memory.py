"""A batch holds what its results need, not every network's engine: each thread group's sessions are freed
when the group ends, and a projection's shared weight and delay cost no memory per synapse. The spikes are
the same whatever the grouping."""

import gc
import weakref

import numpy as np
import pytest

from scpg.backends.native import engine
from scpg.backends.native.engine import NativeBackend
from scpg.instantiation import build_connections
from scpg.lowering import lower
from scpg.model.connectivity import ConnectionList, Connections
from scpg.model.presets import preset
from scpg.sensors.schedule import paper_protocol

NET = preset("paper")


def test_a_batch_frees_each_groups_sessions(monkeypatch):
    alive = []
    real = engine.NativeSession.__init__

    def tracked(self, *args, **kwargs):
        real(self, *args, **kwargs)
        alive.append(weakref.ref(self))

    monkeypatch.setattr(engine.NativeSession, "__init__", tracked)
    monkeypatch.setattr(engine, "MAX_GROUP", 2)
    results = NativeBackend(threads=2).run(NET, paper_protocol("paper-steps"), 300.0, list(range(1, 9)))
    gc.collect()
    assert len(alive) >= 4                           # 8 networks in groups of at most 2
    assert all(ref() is None for ref in alive)       # none outlives the batch: the results hold spikes only
    assert len(results) == 8 and all(r.spikes.times_ms.size > 0 for r in results)


def test_the_spikes_do_not_depend_on_the_grouping(monkeypatch):
    seeds, stim = list(range(1, 7)), paper_protocol("paper-steps")
    one_group = NativeBackend(threads=1).run(NET, stim, 1200.0, seeds)
    monkeypatch.setattr(engine, "MAX_GROUP", 1)
    groups_of_one = NativeBackend(threads=2).run(NET, stim, 1200.0, seeds)
    for a, b in zip(one_group, groups_of_one):
        assert a.seed == b.seed
        assert np.array_equal(a.spikes.times_ms, b.spikes.times_ms)
        assert np.array_equal(a.spikes.senders, b.spikes.senders)


def test_a_shared_weight_costs_no_memory_per_synapse_and_lowers_as_full_arrays():
    drawn = build_connections(NET, 3)
    for c in drawn:
        assert c.weight.strides == (0,) and c.delay.strides == (0,)        # one number each
        assert not c.weight.flags.writeable
        if len(c):
            assert np.all(c.weight == c.projection.weight)
    full = Connections(NET, drawn.seed, tuple(ConnectionList(c.projection, c.pre, c.post, np.array(c.weight),
                                                             np.array(c.delay)) for c in drawn))
    a, b = lower(NET, [drawn]), lower(NET, [full])
    for name in ("targets", "weights", "delays"):
        x, y = getattr(a, name, None), getattr(b, name, None)
        if x is None:
            pytest.skip(f"the lowered network has no {name!r}")
        assert np.array_equal(x, y) and x.flags.c_contiguous


def test_saved_and_loaded_connections_are_the_drawn_ones(tmp_path):
    drawn = build_connections(NET, 5)
    drawn.save(tmp_path / "c.npz")
    back = Connections.load(tmp_path / "c.npz", NET)
    for c, d in zip(drawn, back):
        assert np.array_equal(c.pre, d.pre) and np.array_equal(c.weight, d.weight) and np.array_equal(c.delay, d.delay)


def test_a_batch_holds_no_synapses_and_reads_back_the_ones_it_simulated(monkeypatch):
    """A batch's own draws are not held: the results draw them again from their seeds when read. They are the
    arrays the batch simulated (captured from its sessions), and a result pickles without them."""
    import pickle

    simulated = {}
    real = engine.NativeSession.__init__

    def capture(self, *args, **kwargs):
        real(self, *args, **kwargs)
        simulated.update({s.seed: c for s, c in zip(self.seeds, self.connections)})

    monkeypatch.setattr(engine.NativeSession, "__init__", capture)
    results = NativeBackend(threads=2).run(NET, paper_protocol("paper-steps"), 200.0, [3, 4, 5])
    assert all("_connections" in r.__dict__ and callable(r.__dict__["_connections"]) for r in results)
    assert len(pickle.dumps(results[0])) < 0.5 * sum(c.pre.nbytes + c.post.nbytes for c in simulated[3])
    for r in results:
        got, want = r.connections, simulated[r.seed]
        assert got is r.connections                                   # drawn once, then kept
        assert got.seed == want.seed and got.n_synapses == want.n_synapses > 50_000
        for c, d in zip(got, want):
            assert c.projection == d.projection
            assert all(np.array_equal(getattr(c, k), getattr(d, k)) for k in ("pre", "post", "weight", "delay"))
    given = [build_connections(NET, 9)]
    single = NativeBackend().run(NET, None, 100.0, [3])[0]             # one network keeps what it drew
    assert not callable(single.__dict__["_connections"])
    assert NativeBackend().run(NET, None, 100.0, [3, 4], connections=given * 2)[0].connections is given[0]
