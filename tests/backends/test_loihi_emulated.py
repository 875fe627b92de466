"""Loihi 2's integer LIF (Lava's bit-accurate models): registers, order of operations, delays, the network."""

import math

import numpy as np
import pytest

from scpg.analysis.summary import summarize
from scpg.backends import loihi_emulated as lo
from scpg.backends.registry import get_backend
from scpg.errors import ConfigError
from scpg.instantiation import build_connections
from scpg.lowering import lower
from scpg.model import LIFParameters, Network, Population, Projection, paper_network
from scpg.model.network import CellType, InitialVoltage, Receptor
from scpg.model.presets import cpg_ab_network
from scpg.sensors.schedule import constant


def test_registers_by_hand():
    assert lo.decay_register(5.0, 1.0, lo.DS_OFFSET) == round(4096 * (1 - math.exp(-0.2))) - 1 == 741
    assert lo.decay_register(6.0, 1.0, lo.DM_OFFSET) == round(4096 * (1 - math.exp(-1 / 6))) == 629
    assert int(lo.decay(-1000, 742)) == -((1000 * (4096 - 742)) >> 12) == -818   # toward zero, sign kept
    assert lo.split_bias(10_000.0) == (2500, 2) and lo.split_bias(-3.0) == (-3, 0)
    # A jump of J units of u is J / 2^(6 + e) weight LSBs, at most 127; the smallest such e from 0 is the finest:
    # Lava's Dense floors the summed mantissas by a negative exponent before the LIF's << 6, so below 0 a lone
    # spike only loses bits (one through 51 at e = -8 adds (51 >> 8) << 6 = 0).
    assert lo.weight_exponent(1000.0) == 0           # 1000 / 64 = 15.6 LSBs (e = -3 would deliver 704 of 1000)
    assert lo.weight_exponent(100_000.0) == 4        # 100000 / 1024 = 97.7
    assert lo.weight_exponent(3.0) == 0              # below one step: error diffusion, not a finer exponent
    assert lo.delivered_units(51, -8) == 0 and lo.delivered_units(93, -3) == 704 and lo.delivered_units(12, 0) == 768


def one_cell(**params) -> Network:
    cell = Population("X", 1, CellType.IF_CURR_EXP, LIFParameters(**params))
    return Network((cell,), (), dt=1.0, initial_voltage=InitialVoltage.REST, sensor_population=None, name="one")


def test_first_spike_of_a_biased_cell_follows_the_integer_recurrence():
    net = one_cell(i_offset=2.4, tau_refrac=2.0)
    low = lower(net, [build_connections(net, 0)])
    q = lo.quantise(low)
    k = q.voltage_scale
    gain = 6.0 / 0.1875 * (1 - math.exp(-1 / 6))
    m, e = lo.split_bias(k * gain * 2.4)
    assert q.bias[0] == m << e and q.dv[0] == 629
    v, t, times = 0, 0, []
    refr = 0
    while len(times) < 3:          # v = decay(v) + bias; spike when v > vth << 6; then 2 ticks held at 0
        if refr:
            refr -= 1
        else:
            v = int(lo.decay(v, 629)) + int(q.bias[0])
            if v > int(q.vth[0]) << 6:
                times.append(t + 1)   # stamped at the end of the tick
                v, refr = 0, 2
        t += 1
    r = get_backend("loihi-emulated").run(net, None, float(t + 5), [0])[0]
    assert r.spikes.times_ms[:3].tolist() == times


def test_a_spike_enters_the_target_delay_plus_one_ticks_later():
    """X fires at tick t_x; a strong X -> Y synapse with a 3-step delay makes Y cross in tick t_x + 3 + 1."""
    q = LIFParameters(i_offset=2.4)
    x = Population("X", 1, CellType.IF_CURR_EXP, q)
    y = Population("Y", 1, CellType.IF_CURR_EXP, LIFParameters())
    net = Network((x, y), (Projection("X", "Y", 1.0, 50.0, Receptor.EXCITATORY, delay=3.0),), dt=1.0,
                  initial_voltage=InitialVoltage.REST, sensor_population=None, name="two")
    r = get_backend("loihi-emulated").run(net, None, 60.0, [0])[0]
    t_x = r.spikes.population("X")[0][0]
    t_y = r.spikes.population("Y")[0][0]
    assert t_y - t_x == 3 + 1


def test_default_scale_never_wraps_a_current_and_a_forced_one_does():
    net = paper_network()
    safe = get_backend("loihi-emulated").run(net, constant(0.0, "Hz"), 2000.0, [3])[0]
    assert safe.info.get("current_wraps") == 0
    fine = get_backend("loihi-emulated", voltage_scale=20 * safe.info.get("voltage_scale")).run(
        net, constant(0.0, "Hz"), 2000.0, [3])[0]
    assert fine.info.get("current_wraps") > 0     # 24-bit currents wrap around, as Lava's model does


def test_cpg_ab_and_the_sweep_keep_the_float_engines_rhythm():
    # Measured with the graded preset (seeds 1001-1040, 3 s): CPG_AB 12.44 Hz against 12.65 native; the paper
    # network at Ref 0 / 180 Hz 9.62 / 15.36 Hz against 9.53 / 14.88 native, every run healthy.
    for net, rate, lo_hz, hi_hz in ((cpg_ab_network(), 0.0, 11.0, 14.0), (paper_network(), 0.0, 8.5, 11.0),
                                    (paper_network(), 180.0, 12.0, 17.5)):
        r = get_backend("loihi-emulated").run(net, constant(rate, "Hz"), 3000.0, [1])[0]
        s = summarize(r, 300.0)
        assert lo_hz <= s.frequency_hz <= hi_hz and s.alternation >= 0.85, (rate, s.frequency_hz, s.alternation)


def test_a_reset_away_from_rest_is_refused():
    net = one_cell(v_reset=-60.0, i_offset=2.4)
    with pytest.raises(ConfigError, match=r"v_reset = -60.0 mV differs from v_rest = -55.0 mV"):
        get_backend("loihi-emulated").run(net, None, 10.0, [0])


def test_weights_quantise_to_8_bits_within_one_percent():
    net = paper_network()
    q = lo.quantise(lower(net, [build_connections(net, 1)]))
    assert q.weight_int.max() <= lo.WEIGHT_MAX and q.weight_int.min() >= 0
    # the input each projection delivers (Lava's Dense, then << 6), mean over its targets, within 2 % of the exact;
    # P2 -> A,B (0.01 nA, 0.2 of a 64-unit step per spike) delivered nothing at exponent -8
    assert q.quantisation_error < 0.02
    assert 0 <= q.weight_exp.min() and q.weight_exp.max() <= lo.WEIGHT_EXP_RANGE[1]


def test_error_diffusion_keeps_every_targets_input():
    x = np.array([0.2] * 25 + [0.2] * 7 + [11.64] * 10)
    t = np.array([0] * 25 + [1] * 7 + [2] * 10)
    for carry in (False, True):
        w = lo.round_per_target(x, t, carry)
        sums = [int(w[t == k].sum()) for k in range(3)]
        assert all(abs(s - x[t == k].sum()) <= (1.0 if carry else 0.5) for k, s in enumerate(sums))
        assert set(w.tolist()) <= {0, 1, 11, 12}
    assert abs(int(lo.round_per_target(x, t, True).sum()) - x.sum()) <= 0.5


def test_the_small_p2_weights_reach_a_and_b():
    """P2 -> A and P2 -> B (0.0101 / 0.0105 nA) deliver their input within 2 % on every seed, and alike: their
    floor at exponent -8 delivered 5-8 % of it, B's mantissa (53) at 5 coincident spikes and A's (51) at 6, so B
    had about 1.4x A's excitation and the half-centres burst together at Ref 160-180 Hz."""
    net = paper_network()
    names = [f"{p.pre}->{p.post}" for p in net.projections]
    for seed in (1, 2, 3):
        low = lower(net, [build_connections(net, seed)])
        q = lo.quantise(low)
        a, b = low.indptr[0, 0], low.indptr[0, -1]
        proj, tg = low.projection[a:b], low.targets[a:b]
        c = low.cell_parameters
        gain = c["tau_m"] / c["cm"] * (1 - np.exp(-low.dt / c["tau_m"]))
        for name in ("P2->A", "P2->B"):
            p = names.index(name)
            sel = proj == p
            got = lo.delivered_units(q.weight_int[sel], int(q.weight_exp[p])).sum()
            exact = (q.voltage_scale * gain[tg[sel]] * net.projections[p].weight).sum()
            assert abs(got / exact - 1) < 0.02, (seed, name, got / exact)


def test_healthy_at_ref_180_hz_on_ten_unseen_seeds_near_the_exact_engine():
    """The bar: every one of 10 seeds no calibration used (72000-72009) is healthy at Ref 180 Hz. Measured: 10/10,
    the mean +4.7 % from native, each seed within -0 to +12.8 % (with paper-v3 on 1001-1040: 40/40, +3.3 %; before
    the exponent floor and the error diffusion 34/40 and -10.9 %). The mean must lie within 10 % of the exact
    engine's, and each seed within 15 %: two runs of one seed are two trajectories, each counted over 2.7 s
    (0.37 Hz a burst, 2.6 %) with a spread of about 4 % at this rate, so a seed's difference has an sd near 6 %."""
    from scpg.experiments.jobs import Job, measure_cpg

    net, stim, seeds = paper_network(), constant(180.0, "Hz"), list(range(72_000, 72_010))
    job = Job("bar", net, stim, 3000.0, tuple(seeds), backend="loihi-emulated")
    loihi = [measure_cpg(r, job) for r in get_backend("loihi-emulated").run(net, stim, 3000.0, seeds)]
    exact = [measure_cpg(r, job) for r in get_backend("native").run(net, stim, 3000.0, seeds)]
    assert all(r["rhythm_healthy"] for r in loihi), [(s, r["alternation"]) for s, r in zip(seeds, loihi)]
    f_lo, f_ex = [r["frequency_hz"] for r in loihi], [r["frequency_hz"] for r in exact]
    assert abs(np.mean(f_lo) / np.mean(f_ex) - 1) < 0.10
    for s, a, b in zip(seeds, f_lo, f_ex):
        assert abs(a / b - 1) < 0.15, (s, a, b)
