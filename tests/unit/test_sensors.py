"""Sensor voltage -> Ref rate, and the stimulus schedules."""

import numpy as np
import pytest

from scpg.errors import ConfigError
from scpg.sensors import (
    PAPER_RANDOM_RATES_HZ,
    SensorMapping,
    paper_protocol,
    parse_stimulus,
    random_values,
    read_stimulus_csv,
)


def test_default_mapping_matches_the_text():
    m = SensorMapping()
    assert m.rate_hz(0.0) == 0.0          # "Ref had no activity" at 0 V
    assert m.rate_hz(5.0) == pytest.approx(171.0)  # "5 V ... 171 Hz"
    assert m.rate_hz(2.5) == pytest.approx(85.5)


def test_paper_eq4_is_clamped_and_gives_150_hz_at_5_v():
    m = SensorMapping(kind="paper-eq4")
    assert m.rate_hz(5.0) == pytest.approx(150.0)
    assert m.rate_hz(3.0) == 0.0  # (280*3 - 950)/3 < 0, clamped
    assert m.rate_hz(950 / 280) == pytest.approx(0.0, abs=1e-12)
    assert m.rate_hz(4.0) == pytest.approx((280 * 4 - 950) / 3)


@pytest.mark.parametrize("v", [float("nan"), -0.01, 5.01, float("inf")])
def test_bad_voltages_are_refused_with_range(v):
    with pytest.raises(ConfigError, match=r"allowed: \[0, 5\] V"):
        SensorMapping().rate_hz(v)


def test_paper_steps_protocol():
    s = paper_protocol("paper-steps")
    t = np.array([0, 999, 1000, 1999, 2000, 3500, 4500])
    assert s.rate_hz_at(t).tolist() == [0, 0, 171, 171, 0, 171, 0]


def test_paper_random_and_ramp():
    r = paper_protocol("paper-random")
    assert tuple(r.rate_hz_at(np.arange(10) * 500 + 250)) == PAPER_RANDOM_RATES_HZ
    ramp = paper_protocol("paper-ramp")
    assert ramp.values[-1] == 200.0 and ramp.values[1] - ramp.values[0] == 20.0
    assert ramp.values[-1] / 171.0 == pytest.approx(1.17, abs=0.005)  # "17 % past 171 Hz"


def test_random_schedule_is_seeded():
    a, b, c = (random_values(10, 500, 0, 171, seed=s) for s in (3, 3, 4))
    assert a.values == b.values and a.values != c.values
    assert all(0 <= v <= 171 for v in a.values)


def test_spec_strings():
    s = parse_stimulus("steps:0V@0,5V@1000")
    assert s.rate_hz_at([500, 1500]).tolist() == [0.0, 171.0]
    assert parse_stimulus("constant:120Hz").rate_hz_at([0])[0] == 120.0
    assert parse_stimulus("ramp:start=10,step=5,n=3,period_ms=100").values == (10.0, 15.0, 20.0)
    with pytest.raises(ConfigError, match="steps mixes units"):
        parse_stimulus("steps:0V@0,5Hz@10")
    with pytest.raises(ConfigError, match="is not after"):
        parse_stimulus("steps:0V@0,5V@0")
    with pytest.raises(ConfigError, match="not understood"):
        parse_stimulus("sawtooth:1")


def test_csv_schedule_and_line_numbers(tmp_path):
    f = tmp_path / "s.csv"
    f.write_text("time_ms,voltage_v\n0,0\n# comment\n1000,5\n")
    s = read_stimulus_csv(f)
    assert s.rate_hz_at([500, 1500]).tolist() == [0.0, 171.0]
    f.write_text("time_ms,voltage_v\n0,0\n1000,abc\n")
    with pytest.raises(ConfigError, match=r"s.csv:3: voltage_v = 'abc'"):
        read_stimulus_csv(f)
    f.write_text("time_ms,voltage_v\n0,0\n1000,6\n")
    with pytest.raises(ConfigError, match=r"s.csv:3: voltage_v = 6.0 is out of range"):
        read_stimulus_csv(f)
    f.write_text("t,v\n0,0\n")
    with pytest.raises(ConfigError, match=r"s.csv:1: header"):
        read_stimulus_csv(f)


def test_segments():
    s = paper_protocol("paper-steps")
    assert s.segments(2500) == [(0.0, 1000.0, 0.0), (1000.0, 2000.0, 171.0), (2000.0, 2500.0, 0.0)]


@pytest.mark.parametrize("spec, message", [
    ("random:n=2.5,period_ms=100", "stimulus.n = 2.5 is not an integer"),          # was cut to 2
    ("random:n=3,n=4", "random.n is given twice"),                                # the last one won
    ("random:n=nan", "stimulus.n = nan is not a number; allowed: [1, 100000]"),   # its range, not (-inf, inf)
    ("random:high=1e308", "stimulus.high = 1e+308 is out of range; allowed: [0, 1000] Hz"),   # no overflow warning
    ("random:period_ms=1e308", "stimulus.period_ms = 1e+308 is out of range"),
    ("ramp:step=1e308", "stimulus.step = 1e+308 is out of range"),
    ("ramp:step=200,n=11", "ends the ramp at 2000 Hz"),
    ("steps:0V@0,,5V@100", "has an empty item"),                                  # was taken
    ("random:n=3,", "has an empty item"),
])
def test_a_bad_stimulus_spec_is_one_line_naming_what_was_typed(spec, message):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")                   # numpy's overflow warnings were printed before the error
        with pytest.raises(ConfigError) as err:
            parse_stimulus(spec)
    assert message in str(err.value) and "np." not in str(err.value), str(err.value)
