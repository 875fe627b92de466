"""Determinism, batching and streaming of the built-in engine on the paper's network."""

import numpy as np
import pytest

from scpg.backends.native import NativeBackend
from scpg.backends.native.kernels import HAVE_NUMBA, KERNELS
from scpg.errors import ConfigError
from scpg.instantiation import build_connections, with_weights
from scpg.model import paper_network
from scpg.sensors import paper_protocol

NET = paper_network()
STEPS = paper_protocol("paper-steps")


def same_spikes(a, b):
    return np.array_equal(a.spikes.times_ms, b.spikes.times_ms) and np.array_equal(a.spikes.senders, b.spikes.senders)


def test_same_seed_same_spikes_different_seed_different():
    be = NativeBackend()
    a, b, c = be.run(NET, STEPS, 1500, [5, 5, 6])
    assert same_spikes(a, b)
    assert not same_spikes(a, c)
    assert len(a.spikes.times_ms) > 1000  # a real, active network


def test_a_network_does_not_depend_on_its_batch():
    be = NativeBackend()
    alone = be.run(NET, STEPS, 1500, [11])[0]
    batch = be.run(NET, STEPS, 1500, [3, 11, 4])
    assert same_spikes(alone, batch[1])


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
def test_a_batch_split_over_threads_gives_each_network_its_own_spikes():
    # 7 networks over 3 threads: uneven groups, each group simulated by the serial kernel in its own thread
    seeds = [3, 11, 4, 9, 1, 12, 6]
    threaded = NativeBackend(threads=3).run(NET, STEPS, 1200, seeds)
    one = NativeBackend(threads=1).run(NET, STEPS, 1200, seeds)
    assert threaded[0].info.settings["threads"] == 3 and one[0].info.settings["threads"] == 1
    assert [r.seed for r in threaded] == seeds
    assert all(same_spikes(a, b) for a, b in zip(threaded, one))
    assert same_spikes(threaded[1], NativeBackend().run(NET, STEPS, 1200, [11])[0])
    with pytest.raises(ConfigError, match="threads"):
        NativeBackend(threads=0)


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
def test_numba_and_numpy_kernels_give_identical_spikes():
    a = NativeBackend("numba").run(NET, STEPS, 2000, [2, 3])
    b = NativeBackend("numpy").run(NET, STEPS, 2000, [2, 3])
    assert same_spikes(a[0], b[0]) and same_spikes(a[1], b[1])


def test_streaming_in_small_chunks_equals_one_run():
    be = NativeBackend()
    ref = be.run(NET, STEPS, 1200, [8])[0]
    session = be.open(NET, [8])
    chunks = []
    t = 0
    while t < 1200:
        k = min(7, 1200 - t)
        rates = STEPS.rate_hz_at(np.arange(t, t + k) * NET.dt)[None, :]
        chunks.append(session.advance(k, rate_hz=rates)[0])
        t += k
    dense = np.concatenate(chunks)
    step, cell = np.nonzero(dense)
    assert np.array_equal((step + 1) * NET.dt, ref.spikes.times_ms) and np.array_equal(cell, ref.spikes.senders)
    assert session.t_ms == 1200.0


def test_a_scalar_rate_draws_what_a_per_step_rate_draws():
    # the closed loop passes one float per call (a fast path); the draws and spikes are those of the array path
    a, b = NativeBackend().open(NET, [4]), NativeBackend().open(NET, [4])
    for k, rate in ((5, 90.0), (3, 0.0), (7, 171.0), (1, 1000.0)):
        assert np.array_equal(a.advance(k, rate_hz=rate), b.advance(k, rate_hz=np.full((1, k), rate)))
    assert a.advance(4, rate_hz=90.0)[0, :, slice(*a.slices["Ref"])].any()


def test_streaming_at_per_network_rates_mapped_from_the_sensor_at_the_edge():
    from scpg.sensors.mapping import SensorMapping

    mapping = SensorMapping()
    session = NativeBackend().open(NET, [1, 2])
    out = session.advance(500, rate_hz=mapping.rate_hz(np.array([0.0, 5.0])))
    ref = slice(*session.slices["Ref"])
    rates = out[:, :, ref].sum(axis=(1, 2)) / 50 / 0.5
    assert rates[0] == 0 and rates[1] == pytest.approx(171, rel=0.1)  # 12500 draws: 3 sigma ~ 2.6 %
    with pytest.raises(ConfigError, match=r"sensor voltage = 6.0 V is out of range"):
        mapping.rate_hz(6.0)
    with pytest.raises(ConfigError, match=r"rate_hz = 2000.0 is out of range; allowed: \[0, 1000\] Hz"):
        session.advance(1, rate_hz=2000.0)
    with pytest.raises(TypeError):
        session.advance(1, voltage_v=1.0)  # engines take rates only


def test_given_connections_are_used_exactly():
    conns = build_connections(NET, 42)
    stronger = with_weights(conns, NET.with_projection("P2", "A", weight=0.5))
    assert [len(c) for c in stronger] == [len(c) for c in conns]
    assert stronger.lists[-2].weight[0] == 0.5
    be = NativeBackend()
    a = be.run(NET, STEPS, 800, [1], connections=[conns])[0]
    b = be.run(NET, STEPS, 800, [1], connections=[conns])[0]
    c = be.run(NET, STEPS, 800, [1])[0]
    assert same_spikes(a, b) and not same_spikes(a, c)


def test_connection_statistics_and_weight_independence():
    conns = build_connections(NET, 3)
    for clist in conns:
        n_pre = NET.population(clist.projection.pre).size
        n_post = NET.population(clist.projection.post).size
        p = clist.projection.probability
        n = n_pre * n_post
        # Binomial count within 5 standard deviations (false-failure odds < 1e-6 per projection).
        assert abs(len(clist) - p * n) <= 5 * np.sqrt(n * p * (1 - p))
    heavier = NET.with_projection("A", "P1", weight=3.0)
    again = build_connections(heavier, 3)
    for a, b in zip(conns, again):
        assert np.array_equal(a.pre, b.pre) and np.array_equal(a.post, b.post)


def test_connections_save_load_roundtrip(tmp_path):
    from scpg.model import Connections

    conns = build_connections(NET, 4)
    conns.save(tmp_path / "c.npz")
    back = Connections.load(tmp_path / "c.npz", NET)
    assert all(np.array_equal(x.pre, y.pre) and np.array_equal(x.weight, y.weight) for x, y in zip(conns, back))
    assert back.lists[0].as_list()[0] == (int(conns.lists[0].pre[0]), int(conns.lists[0].post[0]), 4.0,
                                          NET.projections[0].delay)


def test_engine_draws_what_prepare_inputs_hands_to_other_backends():
    from scpg.instantiation import prepare_inputs

    run = NativeBackend().run(NET, STEPS, 2500, [8])[0]
    inputs = prepare_inputs(NET, STEPS, 2500, 8)
    t, idx = run.spikes.population("Ref")
    assert len(t) > 1000
    assert np.array_equal(t, inputs.source_times_ms(NET.dt)[np.lexsort((inputs.source_cells, inputs.source_steps))])
    assert np.array_equal(idx, inputs.source_cells[np.lexsort((inputs.source_cells, inputs.source_steps))])
    assert run.connections.n_synapses == inputs.connections.n_synapses


@pytest.mark.parametrize("kernel", ["numpy"] + (["numba"] if HAVE_NUMBA else []))
def test_a_current_left_without_input_never_becomes_subnormal(kernel):
    """After Ref falls silent, P1's inhibitory current from Ref decays; without the flush it
    reaches the subnormal range in about 6000 steps (exp(-t / 8.75 ms) < 2.2e-308) and stays
    there (x * decay rounds back to x), making every later step slow. With it, the current is
    exactly 0, no state value is subnormal, and the spikes before and after are unchanged
    (the golden files and the cross-simulator tests check the spikes)."""
    from scpg.model.network import CellType, Network, Population, Projection, Receptor

    net = Network((Population("Ref", 20, CellType.SPIKE_SOURCE_POISSON), Population("X", 10)),
                  (Projection("Ref", "X", 1.0, 0.5, Receptor.INHIBITORY),
                   Projection("Ref", "X", 1.0, 0.5, Receptor.EXCITATORY)), sensor_population="Ref")
    session = NativeBackend(kernel).open(net, [1])
    session.advance(50, rate_hz=100.0)
    assert session.state.i_i.max() > 0.1
    session.advance(10_000, rate_hz=0.0)
    tiny = np.finfo(np.float64).tiny
    for name in ("v", "i_e", "i_i", "ring_e", "ring_i"):
        x = np.abs(getattr(session.state, name))
        assert not np.any((x > 0) & (x < tiny)), name
    assert np.all(session.state.i_i == 0.0) and np.all(session.state.i_e == 0.0)


@pytest.mark.parametrize("kernel", sorted(KERNELS))
def test_listed_events_are_the_dense_chunks_spikes_even_for_cells_firing_every_step(kernel):
    """run() takes the spikes the kernel lists as it makes them (sized by the refractory bound: cells
    with no refractory period may fire every step); the numpy kernel reads them from the chunk."""
    from scpg.backends.native.engine import NativeSession
    from scpg.model import LIFParameters, Network, Population

    tonic = Network((Population("X", 100, parameters=LIFParameters(i_offset=50.0, tau_refrac=0.0)),), (),
                    sensor_population=None, name="tonic")
    for net, rate in ((NET, 120.0), (tonic, None)):   # the tonic cells fire every step: the bound is met
        a, b = NativeSession(net, [3, 4], kernel=kernel), NativeSession(net, [3, 4], kernel=kernel)
        for n in (7, 500, 493):
            dense = a.advance(n, rate_hz=rate)
            lists = b.advance_events(n, rate_hz=rate)
            for k in range(2):
                step, cell = np.nonzero(dense[k])
                assert np.array_equal(lists[k][0], step) and np.array_equal(lists[k][1], cell)
    assert len(lists[0][0]) > 0.9 * 493 * 100   # the last chunk: the tonic cells fired (nearly) every step


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
@pytest.mark.parametrize("min_density, kinds", [(0.0, {"dense"}), (2.0, {"uniform"}), (None, {"dense", "uniform"})])
def test_every_synapse_layout_gives_the_reference_kernels_spikes(monkeypatch, min_density, kinds):
    """Dense runs (masked adds over a span), sparse runs of one weight, and the default mix of both
    scatter the same additions in the same order as the numpy reference: identical spikes."""
    from scpg.backends.native import compiled
    from scpg.backends.native.engine import NativeSession

    if min_density is not None:
        monkeypatch.setattr(compiled, "DENSE_MIN_DENSITY", min_density)
    names = {compiled.RUN_DENSE: "dense", compiled.RUN_UNIFORM: "uniform", compiled.RUN_WEIGHTED: "weighted"}
    session = NativeSession(NET, [2, 3])
    assert {names[k] for k in np.unique(compiled.synapse_runs(session.batch).kind)} == kinds
    a = NativeBackend("numba").run(NET, STEPS, 1500, [2, 3])
    b = NativeBackend("numpy").run(NET, STEPS, 1500, [2, 3])
    assert same_spikes(a[0], b[0]) and same_spikes(a[1], b[1])


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
def test_per_synapse_weights_and_cells_of_unequal_constants_give_the_reference_kernels_spikes():
    """Weights that differ synapse by synapse (weighted runs, merged from runs shorter than MIN_RUN) and
    populations with their own tau_m (one cell block each) against the numpy reference."""
    from scpg.backends.native import compiled
    from scpg.backends.native.engine import NativeSession
    from scpg.model.connectivity import ConnectionList, Connections

    net = NET.with_parameters(("P1",), tau_m=12.0).with_parameters(("P2",), tau_m=25.0)
    conns = build_connections(net, 5)
    rng = np.random.default_rng(0)
    jittered = Connections(net, conns.seed, tuple(
        ConnectionList(c.projection, c.pre, c.post, c.weight * rng.uniform(0.5, 1.5, len(c)), c.delay)
        if k % 2 == 0 else c for k, c in enumerate(conns)))
    session = NativeSession(net, [5], connections=[jittered])
    kinds = set(np.unique(compiled.synapse_runs(session.batch).kind).tolist())
    assert compiled.RUN_WEIGHTED in kinds and compiled.RUN_DENSE in kinds
    blocks = compiled.cell_blocks(session.batch)
    assert len(blocks.start) - 1 == 3   # A and B (one driven block), P1, P2
    a = NativeBackend("numba").run(net, STEPS, 1500, [5], connections=[jittered])[0]
    b = NativeBackend("numpy").run(net, STEPS, 1500, [5], connections=[jittered])[0]
    assert len(a.spikes.times_ms) > 1000 and same_spikes(a, b)


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
def test_population_sizes_that_are_not_multiples_of_eight_give_the_reference_kernels_spikes():
    """The threshold scan skips unflagged cells eight at a time; the tail cells (here 187 = 23 * 8 + 3)
    and chunk rows that start off an 8-byte boundary are handled one by one."""
    net = NET.with_population_size(37, ("A", "B")).with_population_size(13, ("P1",))
    a = NativeBackend("numba").run(net, STEPS, 1500, [2, 3])
    b = NativeBackend("numpy").run(net, STEPS, 1500, [2, 3])
    assert all(len(x.spikes.times_ms) > 300 for x in a)
    assert same_spikes(a[0], b[0]) and same_spikes(a[1], b[1])


def test_the_kernels_arguments_are_named_in_its_order():
    """KernelStep + KernelArrays name the compiled kernel's parameters, position by position."""
    import inspect

    from scpg.backends.native import kernels
    from scpg.backends.native.compiled import KernelArrays, compile_batch

    if not kernels.HAVE_NUMBA:
        pytest.skip("numba is not installed")
    from scpg.backends.native import kernels_jit

    names = kernels.KernelStep._fields + KernelArrays._fields
    for fn in (kernels_jit.advance_serial, kernels_jit.advance_batch):
        assert tuple(inspect.signature(fn.py_func).parameters) == names
    assert tuple(inspect.signature(kernels_jit.advance_one.py_func).parameters) == ("b",) + names
    arrays = compile_batch(NET, [build_connections(NET, 3)]).kernel_arrays
    assert isinstance(arrays, KernelArrays) and arrays.v_thresh.shape == arrays.v_reset.shape


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
def test_a_streamed_chunk_in_one_call_is_the_dense_chunk_counted_and_listed():
    """``NativeSession.stream`` (a closed loop's draws, network and A/B counts in one compiled call) gives what
    ``advance`` does: the same draws (so the same spikes, chunk after chunk), A's and B's counts per step and the
    chunk's spike lists; and it declines what it does not do (several networks, a rate out of range)."""
    from scpg.backends.native.engine import NativeSession
    from scpg.lowering import spike_events

    net = paper_network()
    dense, streamed = NativeSession(net, [5]), NativeSession(net, [5])
    a, b = dense.slices["A"], dense.slices["B"]
    total = 0
    for n, rate in ((100, 0.0), (100, 120.0), (37, 180.0), (100, 60.0), (250, 150.0)):
        chunk = dense.advance(n, rate_hz=rate)[0]
        count_a, count_b, step, cell = streamed.stream(n, rate, a, b)
        np.testing.assert_array_equal(count_a, chunk[:, a[0]:a[1]].sum(axis=1))
        np.testing.assert_array_equal(count_b, chunk[:, b[0]:b[1]].sum(axis=1))
        expected = spike_events(chunk)
        assert step.dtype == expected[0].dtype and cell.dtype == expected[1].dtype
        np.testing.assert_array_equal(step, expected[0])
        np.testing.assert_array_equal(cell, expected[1])
        total += count_a.sum() + count_b.sum()
    assert total > 50 and streamed.state.step == dense.state.step      # the half-centre burst, clocks in step
    assert NativeSession(net, [5, 6]).stream(10, 100.0, a, b) is None
    assert streamed.stream(10, 1e6, a, b) is None
