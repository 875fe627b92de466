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
    alt = np.mean([x["alternation"] for x in s])
    f_pop = np.mean([(x["population_frequency_hz"]["A"] + x["population_frequency_hz"]["B"]) / 2 for x in s])
    f_ab = np.mean([x["frequency_hz"] for x in s])
    assert alt >= 0.9
    assert f_pop == pytest.approx(5.8, abs=1.0)
    assert f_ab == pytest.approx(2 * f_pop)  # CPG_AB counts the bursts of both
    # A and B are in antiphase: their smoothed rates are not positively correlated.
    assert np.mean([x["ab_rate_correlation"] for x in s]) < 0.1


def test_cpg_ab_is_faster_at_10_na():
    slow = np.mean([x["frequency_hz"] for x in measure(cpg_ab_network(i_st=2.2), None, 3000)])
    fast = np.mean([x["frequency_hz"] for x in measure(cpg_ab_network(i_st=10.0), None, 3000)])
    assert fast >= slow + 1.0


def test_frequency_rises_with_the_ref_rate():
    net = paper_network()
    f = [np.mean([x["frequency_hz"] for x in measure(net, constant(rate, "Hz"), 3000)]) for rate in (0, 90, 180)]
    assert f[0] < f[1] < f[2]
    assert f[2] - f[0] >= 2.5        # paper: 9.5 -> 14.9 Hz
    assert 8.0 <= f[0] <= 12.0 and 12.5 <= f[2] <= 17.0


def test_zero_and_five_volt_steps_lower_and_raise_the_frequency():
    s = measure(paper_network(), paper_protocol("paper-steps"), 5000)
    low = [seg["frequency_hz"] for x in s for seg in x["segments"] if seg["ref_rate_hz"] == 0.0]
    high = [seg["frequency_hz"] for x in s for seg in x["segments"] if seg["ref_rate_hz"] > 0.0]
    assert np.mean(high) >= np.mean(low) + 2.5   # paper: about 8 <-> 15 Hz
    # Each 5 V segment is faster than the 0 V segment before it, in every seed.
    for x in s:
        segs = x["segments"]
        assert segs[1]["frequency_hz"] > segs[0]["frequency_hz"]
        assert segs[3]["frequency_hz"] > segs[2]["frequency_hz"]
