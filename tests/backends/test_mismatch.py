"""Device mismatch (scpg.model.mismatch): seeded, exact where it claims to be, nothing where it is zero."""

import numpy as np
import pytest

from scpg.backends.native import NativeBackend
from scpg.errors import ConfigError
from scpg.instantiation import run_connections
from scpg.model import paper_network
from scpg.model.mismatch import MISMATCH_STREAM, Mismatch
from scpg.model.network import CellType, Network, Population, Projection, Receptor
from scpg.model.parameters import LIFParameters
from scpg.sensors import constant

N = 5
W_NA = 0.3
BASE = LIFParameters(tau_refrac=2.0, i_offset=2.1)


def driven(n_pops: int, cells: int, params) -> Network:
    """``n_pops`` populations of ``cells`` LIF cells, each driven by every one of 20 Poisson cells (p = 1)."""
    pops = [Population(f"A{k}", cells, CellType.IF_CURR_EXP, params[k]) for k in range(n_pops)]
    pops.append(Population("Ref", 20, CellType.SPIKE_SOURCE_POISSON))
    projs = [Projection("Ref", f"A{k}", 1.0, W_NA, Receptor.EXCITATORY, 1.0) for k in range(n_pops)]
    return Network(tuple(pops), tuple(projs), sensor_population="Ref")


def spikes_per_cell(result, names):
    out = []
    for name in names:
        times, senders = result.spikes.population(name)
        out += [times[senders == i] for i in range(result.network.population(name).size)]
    return out


def test_threshold_and_bias_mismatch_behave_as_cells_with_those_parameters():
    """The equivalence the module rests on: a cell whose threshold distance is k times the nominal one and whose
    bias is m times it fires as the nominal cell with its inputs divided by k and its bias scaled by m / k.
    Reference: one population per cell with that threshold and bias, run without mismatch."""
    seed = 7
    nominal = driven(1, N, [BASE])
    mm = Mismatch(weight=0.0, i_offset=0.2, threshold=0.2)
    # the factors, drawn as the module documents: the run seed's fourth stream, thresholds then biases
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(MISMATCH_STREAM,)))
    k = 1.0 + rng.uniform(-0.2, 0.2, N)     # each cell's threshold distance factor
    m = 1.0 + rng.uniform(-0.2, 0.2, N)     # each cell's bias factor
    assert np.ptp(k) > 0.05 and np.ptp(m) > 0.05
    delta = BASE.v_thresh - BASE.v_rest
    per_cell = [LIFParameters(tau_refrac=2.0, i_offset=BASE.i_offset * m[i], v_thresh=BASE.v_rest + k[i] * delta)
                for i in range(N)]
    reference = driven(N, 1, per_cell)
    stim = constant(150.0, "Hz")
    got = NativeBackend().run(nominal, stim, 2000.0, [seed], mismatch=mm)[0]
    want = NativeBackend().run(reference, stim, 2000.0, [seed])[0]
    got_cells, want_cells = spikes_per_cell(got, ["A0"]), spikes_per_cell(want, [f"A{i}" for i in range(N)])
    assert sum(len(t) for t in want_cells) > 100
    for g, w in zip(got_cells, want_cells):
        # equal up to rounding: a step's crossing may move by one step where V meets the threshold within 1e-12 mV
        assert abs(len(g) - len(w)) <= 1
        n = min(len(g), len(w))
        assert np.mean(g[:n] == w[:n]) >= 0.98


def test_zero_mismatch_changes_no_spike_and_mismatch_changes_them():
    net = paper_network()
    stim = constant(100.0, "Hz")
    plain = NativeBackend().run(net, stim, 800.0, [3, 4])
    zero = NativeBackend().run(net, stim, 800.0, [3, 4], mismatch=Mismatch(0.0, 0.0, 0.0))
    jittered = NativeBackend().run(net, stim, 800.0, [3, 4], mismatch=Mismatch())
    for a, b, c in zip(plain, zero, jittered):
        assert np.array_equal(a.spikes.times_ms, b.spikes.times_ms)
        assert np.array_equal(a.spikes.senders, b.spikes.senders)
        assert not (len(a.spikes.times_ms) == len(c.spikes.times_ms)
                    and np.array_equal(a.spikes.senders, c.spikes.senders))


def test_the_numpy_kernel_applies_the_same_mismatch():
    net = driven(1, N, [BASE])
    mm = Mismatch(weight=0.1, i_offset=0.2, threshold=0.2)
    stim = constant(120.0, "Hz")
    fast = NativeBackend(kernel="numba").run(net, stim, 1000.0, [5], mismatch=mm)[0]
    ref = NativeBackend(kernel="numpy").run(net, stim, 1000.0, [5], mismatch=mm)[0]
    assert len(fast.spikes.times_ms) > 20
    assert np.array_equal(fast.spikes.times_ms, ref.spikes.times_ms)
    assert np.array_equal(fast.spikes.senders, ref.spikes.senders)


def test_a_seed_gives_one_mismatch_and_another_seed_another():
    net = paper_network()
    conns = run_connections(net, 11)
    (c1, g1), (c2, g2) = Mismatch().draw(net, conns, 11), Mismatch().draw(net, conns, 11)
    assert np.array_equal(g1, g2) and all(np.array_equal(a.weight, b.weight) for a, b in zip(c1, c2))
    _, g3 = Mismatch().draw(net, conns, 12)
    assert not np.array_equal(g1, g3)
    # factors stay in their ranges: bias gain = (1 +- 0.1) / (1 +- 0.1)
    assert g1.min() >= 0.9 / 1.1 - 1e-12 and g1.max() <= 1.1 / 0.9 + 1e-12
    for a, b in zip(conns, c1):
        ratio = b.weight / a.weight
        assert ratio.min() >= 0.9 / 1.1 - 1e-12 and ratio.max() <= 1.1 / 0.9 + 1e-12


def test_bad_mismatch_is_refused_by_name():
    with pytest.raises(ConfigError, match=r"mismatch\.weight.*0\.7"):
        Mismatch(weight=0.7)
    bad = driven(1, 2, [LIFParameters(v_reset=-60.0, v_rest=-55.0, i_offset=2.0)])
    with pytest.raises(ConfigError, match=r"populations\.A0\.parameters\.v_reset"):
        Mismatch().draw(bad, run_connections(bad, 1), 1)
