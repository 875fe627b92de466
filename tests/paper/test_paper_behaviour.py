"""The paper's headline behaviours (section 3.1), measured on spikes at reduced size.

Targets are the paper's Brian 2 column. Tolerances: frequencies are bursts counted
over a few seconds (quantum 1/T ~ 0.3 Hz per population) averaged over 4 seeds, and
seed-to-seed spread of the calibrated network is about 0.5 Hz; we allow about twice
the calibration's residual (docs/model.md) so that the tests fail if the model or the
measurement drifts, not when a seed is unlucky.
"""

import numpy as np
import pytest

from scpg.analysis import summarize
from scpg.backends.native import NativeBackend
from scpg.model import cpg_ab_network, paper_network
from scpg.sensors import constant, paper_protocol

SEEDS = [201, 202, 203, 204]
pytestmark = pytest.mark.paper


def measure(net, stimulus, duration_ms, start_ms=300.0):
    results = NativeBackend().run(net, stimulus, duration_ms, SEEDS)
    return [summarize(r, start_ms) for r in results]


def test_cpg_ab_alternates_at_2p2_na_near_5p8_hz_per_population():
    s = measure(cpg_ab_network(), None, 4000)
    alt = np.mean([x.alternation for x in s])
    f_pop = np.mean([(x.population_frequency_hz["A"] + x.population_frequency_hz["B"]) / 2 for x in s])
    f_ab = np.mean([x.frequency_hz for x in s])
    assert alt >= 0.9
    assert f_pop == pytest.approx(5.8, abs=1.0)
    assert f_ab == pytest.approx(2 * f_pop)  # CPG_AB counts the bursts of both
    # A and B are in antiphase: their smoothed rates are not positively correlated.
    assert np.mean([x.ab_rate_correlation for x in s]) < 0.1


def test_stronger_bias_speeds_the_rhythm_and_10_na_adds_noise():
    """Section 3.1.1: more I_st, faster and noisier. On paper-v3 (A<->B 0.58 nA), measured on these seeds:
    12.6 Hz at 2.2 nA (alternation 1.0), 23 Hz at 3 nA (0.96), 44 Hz at 10 nA with 3.6x the spikes and the
    alternation down to 0.82 (between 4 and 7 nA it falls to 0.2-0.5; docs/model.md)."""
    v3 = {"calibration": "paper-v3"}
    base = measure(cpg_ab_network(i_st=2.2, **v3), None, 3000)
    mid = measure(cpg_ab_network(i_st=3.0, **v3), None, 3000)
    high = measure(cpg_ab_network(i_st=10.0, **v3), None, 3000)
    f = [np.mean([x.frequency_hz for x in s]) for s in (base, mid, high)]
    assert f[1] >= 1.5 * f[0] and f[2] >= 2 * f[0]
    assert np.mean([x.alternation for x in mid]) >= 0.85
    rate = [np.mean([x.rate_hz["A"] + x.rate_hz["B"] for x in s]) for s in (base, high)]
    assert rate[1] >= 3 * rate[0]
    alt = [np.mean([x.alternation or 0.0 for x in s]) for s in (base, high)]
    assert alt[1] < alt[0] - 0.1   # noisier: the half-centres overlap more often


def test_the_hardware_preset_trades_the_10_na_caption_for_spinnakers_cpg_ab():
    """The paper preset's A<->B (0.81 nA) keeps SpiNNaker's CPG_AB alone under 13 Hz, and at that weight
    one half-centre wins at 10 nA (docs/model.md, "The 10 nA caption against SpiNNaker"): still faster at
    3 nA, but at 10 nA a lock, one side tonic and the other silent."""
    base = measure(cpg_ab_network(i_st=2.2), None, 3000)
    mid = measure(cpg_ab_network(i_st=3.0), None, 3000)
    high = measure(cpg_ab_network(i_st=10.0), None, 3000)
    f = [np.mean([x.frequency_hz for x in s]) for s in (base, mid)]
    assert f[1] >= 1.5 * f[0]
    assert all(not x.rhythm.healthy and (x.rhythm.tonic or x.rhythm.silent) for x in high)


def test_frequency_rises_with_the_ref_rate():
    net = paper_network()
    f = [np.mean([x.frequency_hz for x in measure(net, constant(rate, "Hz"), 3000)]) for rate in (0, 90, 180)]
    assert f[0] < f[1] < f[2]
    assert f[2] - f[0] >= 2.5        # paper: 9.5 -> 14.9 Hz
    assert 8.0 <= f[0] <= 12.0 and 12.5 <= f[2] <= 17.0


def test_zero_and_five_volt_steps_lower_and_raise_the_frequency():
    s = measure(paper_network(), paper_protocol("paper-steps"), 5000)
    low = [seg.frequency_hz for x in s for seg in x.segments[2:] if seg.ref_rate_hz == 0.0]
    high = [seg.frequency_hz for x in s for seg in x.segments if seg.ref_rate_hz > 0.0]
    # Segments are 900 ms after the transient: one burst more or less is 1.1 Hz.
    assert np.mean(high) >= np.mean(low) + 2.0   # paper: about 8 <-> 15 Hz
    # Most 5 V segments are faster than the 0 V segment before them (a rhythm can stall once).
    pairs = [x.segments[k + 1].frequency_hz > x.segments[k].frequency_hz for x in s for k in (0, 2)]
    assert np.mean(pairs) >= 0.75


UNSEEN_SWEEP = list(range(71_000, 71_012))   # no calibration stage used these seeds (docs/model.md)


def test_the_rhythm_follows_the_sensor_in_graded_steps_on_unseen_seeds():
    """The graded preset's point: every 20 Hz of Ref moves the rhythm, with no plateau. The calibration's
    validation (200 held-out seeds) has every step in 0.3-1.2 Hz; here 12 other unseen seeds, 3 s each.
    A step's mean over 12 seeds has a standard error of about 0.07 Hz (per-seed sd 0.15-0.3 Hz), so a
    step is asserted in [0.15, 1.5] Hz: the plateaus of ``paper-v2`` (steps of 0.0-0.1 Hz over 70-140 Hz)
    fail it, a graded curve does not. The two ends are the paper's 9.5 and 14.9 Hz within 0.7 Hz."""
    rates = [float(r) for r in range(0, 181, 20)]
    n_steps = 3000
    per = np.repeat(rates, len(UNSEEN_SWEEP))[:, None] * np.ones((1, n_steps))
    res = NativeBackend().run(paper_network(), None, 3000.0, UNSEEN_SWEEP * len(rates), rates_hz=per)
    f = np.array([summarize(r, 300.0).frequency_hz for r in res]).reshape(len(rates), len(UNSEEN_SWEEP)).mean(1)
    steps = np.diff(f)
    assert np.all(steps >= 0.15) and np.all(steps <= 1.5), np.round(steps, 2)
    assert f[0] == pytest.approx(9.5, abs=0.7) and f[-1] == pytest.approx(14.9, abs=0.7)


def test_p2_excites_cpg_ab_measurably():
    """"2 excites CPG_AB" (section 2.2.2) is not vestigial: without P2 -> A, B the rhythm at Ref 180 Hz
    is slower by more than 0.3 Hz (the calibration's ablation measures the effect on 20 held-out seeds)."""
    net = paper_network()
    cut = net.with_projection("P2", "A", weight=0.0).with_projection("P2", "B", weight=0.0)
    f = [np.mean([x.frequency_hz for x in measure(n, constant(180.0, "Hz"), 3000)]) for n in (net, cut)]
    assert f[0] - f[1] > 0.3, f
