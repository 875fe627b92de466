"""Random input never ends in a traceback: a result, or one ConfigError (property-based, hypothesis)."""

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scpg.errors import ConfigError
from scpg.experiments.config import config_from_dict
from scpg.sensors.schedule import Stimulus, parse_stimulus, read_stimulus_csv

FAST = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

spec_parts = st.sampled_from(["steps:", "random:", "ramp:", "const:", "paper-steps", "paper-ramp", "0V@0", "5V@1000",
                              "90Hz@0", ",", "@", "V", "Hz", "n=3", "period_ms=500", "low=0", "high=171",
                              "seed=1", "-1", "nan", "inf", "1e400", "x", " ", "=", ":"])


@FAST
@given(st.lists(spec_parts, max_size=8).map("".join) | st.text(max_size=40))
def test_any_stimulus_spec_is_a_schedule_or_one_line_error(spec):
    try:
        stim = parse_stimulus(spec)
    except ConfigError as err:
        assert "\n" not in str(err)
        return
    assert isinstance(stim, Stimulus)
    assert all(math.isfinite(v) for v in stim.values)


@FAST
@given(st.lists(st.tuples(st.one_of(st.floats(allow_nan=True), st.text(max_size=6)),
                          st.one_of(st.floats(allow_nan=True), st.text(max_size=6))), max_size=6),
       st.sampled_from(["time_ms,voltage_v", "time_ms,rate_hz", "t,v", ""]))
def test_any_stimulus_csv_is_a_schedule_or_one_line_error(tmp_path_factory, rows, header):
    path = tmp_path_factory.mktemp("csv") / "s.csv"
    path.write_text(header + "\n" + "\n".join(f"{a},{b}" for a, b in rows) + "\n")
    try:
        stim = read_stimulus_csv(path)
    except ConfigError as err:
        assert "\n" not in str(err)
        return
    assert stim.times_ms[0] == 0.0 and list(stim.times_ms) == sorted(stim.times_ms)


values = st.one_of(st.none(), st.booleans(), st.integers(-10, 10**20), st.floats(allow_nan=True),
                   st.text(max_size=8), st.lists(st.integers(-2, 5), max_size=3))
population = st.fixed_dictionaries({}, optional={
    "name": st.one_of(st.sampled_from(["A", "B", "Ref", "1"]), values), "size": values,
    "cell_type": st.one_of(st.sampled_from(["IF_curr_exp", "SpikeSourcePoisson", "HH_cond_exp"]), values),
    "parameters": st.dictionaries(st.sampled_from(["v_rest", "v_thresh", "tau_m", "cm", "tau_refrac", "x"]),
                                  values, max_size=3)})
projection = st.fixed_dictionaries({}, optional={
    "pre": st.sampled_from(["A", "B", "Ref", "Z"]), "post": st.sampled_from(["A", "B", "Ref"]),
    "probability": values, "weight": values, "receptor": st.sampled_from(["excitatory", "inhibitory", "gaba"]),
    "delay": values, "x": values})
network = st.one_of(
    st.fixed_dictionaries({"preset": st.sampled_from(["paper", "cpg-ab", "paper-v1", "nope"])},
                          optional={"dt": values, "name": values, "initial_voltage": values}),
    st.fixed_dictionaries({}, optional={"populations": st.lists(population, max_size=3),
                                        "projections": st.lists(projection, max_size=3),
                                        "sensor_population": values, "dt": values, "bogus": values}))
sections = st.fixed_dictionaries({}, optional={
    "run": st.dictionaries(st.sampled_from(["duration_ms", "seed", "backend", "bogus"]), values, max_size=3),
    "network": network,
    "stimulus": st.dictionaries(st.sampled_from(["spec", "times_ms", "values", "unit", "mapping", "bogus"]), values,
                                max_size=3),
})


@FAST
@given(sections)
def test_any_config_table_is_a_config_or_one_line_error(data):
    try:
        config_from_dict(data)
    except ConfigError as err:
        assert "\n" not in str(err)


@FAST
@given(st.lists(st.binary(max_size=40), max_size=10), st.sampled_from(["counts", "volts"]))
def test_any_serial_byte_stream_gives_samples_in_range_or_counted_rejects(chunks, kind):
    """A sensor line is a voltage in [0, 5] V, or is counted as garbage, out of range or partial."""
    from scpg.sensors.serial_fsr import MAX_LINE_BYTES, LineReader, SampleFormat

    fmt, reader = SampleFormat(kind), LineReader()
    for chunk in chunks:
        for line in reader.feed(chunk):
            assert len(line) <= MAX_LINE_BYTES + max(len(c) for c in chunks)
            status, volts = fmt.parse(line)
            assert status in ("valid", "garbage", "out_of_range")
            if status == "valid":
                assert 0.0 <= volts <= 5.0
            else:
                assert volts is None
    assert len(reader.buffer) <= MAX_LINE_BYTES + max((len(c) for c in chunks), default=0)


def test_a_cell_type_with_a_newline_is_one_line():
    """Found by the property above: a cell_type of '\\n' with parameters used to reach a message unquoted."""
    import pytest

    with pytest.raises(ConfigError) as err:
        config_from_dict({"network": {"populations": [{"name": "A", "size": 2, "cell_type": "\n", "parameters": {}}]}})
    assert "\n" not in str(err.value) and "cell_type = '\\n' is an unknown cell type" in str(err.value)
