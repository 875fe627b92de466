"""The SpiNNaker fixed-point mode: its arithmetic against hand-computed values, and the network."""

import math

import numpy as np
import pytest

from scpg.backends import spinnaker_emulated as fx
from scpg.backends.registry import get_backend
from scpg.errors import ConfigError
from scpg.experiments.compare import spike_agreement
from scpg.instantiation import build_connections
from scpg.model import paper_network
from scpg.sensors.schedule import constant


def test_accum_rounds_to_nearest_and_saturates():
    assert fx.to_accum(1.0) == 32768
    assert fx.to_accum(-55.0) == -55 * 32768
    assert fx.to_accum(0.6 * 2 ** -15) == 1    # 0.6 LSB -> 1
    assert fx.to_accum(0.4 * 2 ** -15) == 0
    assert fx.to_accum(3 * 2 ** -16) == 2      # 1.5 LSB -> 2 (ties to even, as numpy.rint)
    assert fx.to_accum(1e6) == fx.ACCUM_MAX    # 65535.99997 is the largest s16.15
    assert fx.to_accum(-1e6) == fx.ACCUM_MIN
    assert fx.from_accum(fx.ACCUM_MAX) == pytest.approx(65536 - 2 ** -15)


def test_multiplication_rounds_to_nearest():
    a, b = fx.to_accum(1.5), fx.to_accum(2.25)
    assert fx.mult_round_nearest(a, b) == fx.to_accum(3.375)
    # 1 LSB x 0.5 = half an LSB: rounded to nearest gives 1 LSB (truncation would give 0).
    assert fx.mult_round_nearest(1, fx.to_accum(0.5)) == 1
    assert fx.mult_round_nearest(fx.to_accum(300.0), fx.to_accum(300.0)) == fx.ACCUM_MAX  # 90000 saturates


def test_decay_truncates_and_init_factor():
    d = fx.to_u032(math.exp(-1 / 5))
    assert d == round(math.exp(-0.2) * 2 ** 32)
    x = fx.to_accum(2.0)
    assert fx.decay_s1615(x, d) == (x * d) >> 32
    assert fx.from_accum(fx.decay_s1615(x, d)) == pytest.approx(2 * math.exp(-0.2), abs=2 ** -15)
    assert fx.init_factor(5.0, 1.0) == pytest.approx(5 * (1 - math.exp(-0.2)))  # 0.9063
    with pytest.raises(ConfigError, match="fraction"):
        fx.to_u032(1.0)


def test_weight_quantisation_and_shift():
    assert fx.ring_buffer_shift(3.0) == 2 and fx.ring_buffer_shift(4.0) == 3 and fx.ring_buffer_shift(0.3) == 0
    shift = fx.ring_buffer_shift(40.0)                  # 6: range up to 64 nA
    assert shift == 6 and fx.weight_scale(shift) == 2 ** 9
    w = fx.quantise_weights([0.0094, 1.5323], shift)    # the paper preset's smallest and a mid weight
    assert list(w) == [round(0.0094 * 512), round(1.5323 * 512)]
    assert w[0] == 5                                   # 0.0094 nA becomes 5/512 = 0.00977 nA: 4 % off
    assert fx.from_accum(fx.weight_to_input(w[1], shift)) == pytest.approx(w[1] / 512)
    assert fx.quantise_weights([1000.0], shift)[0] == fx.RING_MAX


def test_first_spike_of_a_driven_cell_matches_hand_computation():
    # One cell, no synapses, 2.2 nA: alpha = I R + v_rest = 70.4 - 55 = 15.4 mV, just above the 15 mV
    # threshold, so the crossing step depends on every rounding of V <- alpha - exp_TC (alpha - V).
    from scpg.instantiation import prepare_inputs
    from scpg.model.network import Network, Population
    from scpg.model.parameters import LIFParameters

    q = LIFParameters(i_offset=2.2)
    net = Network((Population("A", 1, parameters=q),), (), sensor_population=None, name="one")
    r = get_backend("spinnaker-emulated").run(net, None, 200, [1])[0]
    v = int(fx.to_accum(prepare_inputs(net, None, 200, 1).v_init_mv[0]))
    alpha = int(fx.mult_round_nearest(fx.to_accum(2.2), fx.to_accum(q.tau_m / q.cm))) + int(fx.to_accum(q.v_rest))
    exp_tc = int(fx.to_accum(math.exp(-1 / q.tau_m)))
    thresh = int(fx.to_accum(q.v_thresh))
    step = 0
    while True:
        v = alpha - int(fx.mult_round_nearest(exp_tc, alpha - v))
        if v >= thresh:
            break
        step += 1
    assert r.spikes.times_ms[0] == step + 1  # stamped at the end of the crossing step
    assert len(r.spikes.times_ms) >= 2


def test_network_rhythm_and_divergence_from_the_float_engine():
    net = paper_network()
    emu = get_backend("spinnaker-emulated").run(net, constant(90.0, "Hz"), 2000, [3])[0]
    exact = get_backend("native").run(net, constant(90.0, "Hz"), 2000, [3])[0]
    a = spike_agreement(exact.spikes, emu.spikes, tolerance_ms=1.0)
    assert not a["identical"] and a["identical_until_ms"] < 50   # the numerics differ from the first bursts on
    assert a["shared_fraction"] > 0.5                            # but it is the same network, same input
    assert np.array_equal(emu.spikes.population("Ref")[0], exact.spikes.population("Ref")[0])
    from scpg.analysis.summary import summarize

    s = summarize(emu, 300)
    assert s.alternation > 0.8 and 8.0 < s.frequency_hz < 30.0
    # The largest relative error is that of the smallest weight (P2 -> A, 0.0101 nA: 3 units of the 16-bit
    # weight at A's excitatory shift 7, 0.0117 nA), docs/spinnaker.md; with the project's ring-buffer
    # statistic nothing saturates.
    assert emu.info.get("weight_quantisation_error") < 0.2
    assert emu.info.get("ring_buffer_saturations") == 0
    shifts = emu.info.get("ring_buffer_shifts")
    assert set(shifts) == {"A", "B", "P1", "P2"} and shifts["A"][0] < shifts["P1"][0]   # per population


def test_shifts_are_sized_per_population_as_spynnaker_does():
    """A large weight onto one population (A -> P1, 158 nA) coarsens P1's excitatory weights only: with one
    shift for the whole network P2 -> A's 0.01 nA rounds to zero; with sPyNNaker's per-population shifts
    it keeps 3 units. And sPyNNaker's default statistic (30 Hz) saturates the ring buffers, 200 Hz does not."""
    from scpg.backends.spinnaker_emulated import DEFAULT_SPIKES_PER_SECOND, lower_network

    net = paper_network()
    conns = build_connections(net, 3)
    fx200, fx30 = lower_network(net, conns, DEFAULT_SPIKES_PER_SECOND), lower_network(net, conns, 30.0)
    assert DEFAULT_SPIKES_PER_SECOND == 200.0
    assert all(fx200.shifts[p][r] > fx30.shifts[p][r] for p in fx200.shifts for r in (0, 1))
    lo, hi = fx200.shifts["A"][0], fx200.shifts["P1"][0]
    assert hi - lo >= 4 and fx200.quantisation_error < 0.2
    runs = {sps: get_backend("spinnaker-emulated", spikes_per_second=sps).run(net, constant(0.0, "Hz"), 1000, [3])[0]
            for sps in (30.0, DEFAULT_SPIKES_PER_SECOND)}
    assert runs[30.0].info.get("ring_buffer_saturations") > 10_000
    assert runs[DEFAULT_SPIKES_PER_SECOND].info.get("ring_buffer_saturations") == 0


def test_refuses_a_time_step_the_board_does_not_run():
    net = paper_network()
    net = net.__class__(net.populations, net.projections, dt=0.5, sensor_population="Ref", name="paper")
    with pytest.raises(ConfigError, match="dt = 0.5 ms is not supported by spinnaker-emulated"):
        get_backend("spinnaker-emulated").run(net, None, 10, [1])


@pytest.mark.parametrize("name", ["spinnaker-emulated", "loihi-emulated"])
def test_an_integer_engine_refuses_a_run_that_overflows_its_spike_buffer(name, monkeypatch):
    """The kernels count past the end of the output buffer without writing there; the base refuses the run."""
    from scpg.backends import fixed_point
    from scpg.backends.registry import get_backend
    from scpg.errors import ConfigError
    from scpg.model import paper_network

    net = paper_network(n=20)
    whole = get_backend(name).run(net, None, 300.0, [4])[0]
    fired = int(np.count_nonzero(whole.spikes.senders < sum(p.size for p in net.populations if not p.is_source)))
    assert fired > 10
    monkeypatch.setattr(fixed_point, "MAX_LISTED_SPIKES", fired)
    again = get_backend(name).run(net, None, 300.0, [4])[0]   # exactly at the cap: the same spikes
    assert np.array_equal(again.spikes.times_ms, whole.spikes.times_ms)
    monkeypatch.setattr(fixed_point, "MAX_LISTED_SPIKES", fired - 1)
    with pytest.raises(ConfigError, match=f"the run fired {fired} cell spikes; allowed: at most {fired - 1}"):
        get_backend(name).run(net, None, 300.0, [4])
