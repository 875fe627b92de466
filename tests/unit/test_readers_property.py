"""Readers that distrust files, by property: whatever arrays a spikes.npz holds, or whatever JSON a calibration's
settings are, the reader gives a valid result or one ConfigError line; never another exception."""

from __future__ import annotations

import json

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from scpg.errors import ConfigError
from scpg.experiments.calibration import Settings
from scpg.model import paper_network
from scpg.results import SpikeData

NET = paper_network(n=8)


def read_or_one_line(read, *args):
    """``read(*args)``'s result, or None where it refused in one ConfigError line (any other exception fails)."""
    try:
        return read(*args)
    except ConfigError as err:
        assert "\n" not in str(err), str(err)
        return None
KEYS = ("times_ms", "senders", "populations", "slices", "duration_ms")

arrays = st.one_of(
    hnp.arrays(st.sampled_from([np.float64, np.float32, np.int32, np.int64, np.uint8, np.bool_]),
               hnp.array_shapes(min_dims=0, max_dims=2, max_side=6)),
    st.just(np.array(["A", "B", "1", "2", "Ref"])),
    st.just(np.array([[0, 8], [8, 16], [16, 24], [24, 32], [32, 82]])),
    st.just(np.float64(1000.0)),
    hnp.arrays(np.float64, st.integers(0, 20), elements=st.floats(-10, 2000) | st.just(np.nan) | st.just(np.inf)),
)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.dictionaries(st.sampled_from(KEYS + ("extra",)), arrays, max_size=6))
def test_any_spikes_file_is_spikes_or_one_line(tmp_path, content):
    path = tmp_path / "spikes.npz"
    np.savez(path, **content)
    try:
        s = SpikeData.load(path, NET)
    except ConfigError as err:
        assert "\n" not in str(err) and str(path) in str(err)
        return
    # What it accepted holds what a run's spikes hold.
    assert s.times_ms.ndim == 1 and s.times_ms.size == s.senders.size
    assert np.all(np.isfinite(s.times_ms)) and (s.times_ms.size == 0 or 0 <= s.times_ms.min())
    assert {n: b - a for n, (a, b) in s.slices.items()} == {p.name: p.size for p in NET.populations}


json_values = st.recursive(st.none() | st.booleans() | st.floats(allow_nan=True) | st.integers() | st.text(max_size=5),
                           lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner,
                                                                                        max_size=4),
                           max_leaves=20)


@settings(max_examples=150, deadline=None)
@given(st.dictionaries(st.sampled_from(list(Settings.__dataclass_fields__) + ["nonsense"]), json_values, max_size=5))
def test_any_settings_record_is_settings_or_one_line(data):
    try:
        s = Settings.from_dict(json.loads(json.dumps(data)))
    except ConfigError as err:
        assert "\n" not in str(err)
        return
    assert isinstance(s, Settings)


text = st.text(alphabet=st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=300)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.one_of(text, st.builds(lambda rows: "time_ms,voltage_v\n" + rows, text),
                 st.builds(lambda rows: "time_ms,rate_hz\n" + rows, text)))
def test_any_stimulus_csv_is_a_stimulus_or_one_line(tmp_path, content):
    from scpg.sensors.schedule import read_stimulus_csv

    path = tmp_path / "s.csv"
    path.write_text(content)
    stim = read_or_one_line(read_stimulus_csv, path)
    assert stim is None or all(b > a for a, b in zip(stim.times_ms, stim.times_ms[1:]))


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.one_of(text, st.builds(lambda t: "[network]\n" + t, text), st.builds(lambda t: "[run]\n" + t, text)))
def test_any_toml_config_is_a_config_or_one_line(tmp_path, content):
    from scpg.experiments.config import RunConfig, load_config

    path = tmp_path / "c.toml"
    path.write_text(content)
    cfg = read_or_one_line(load_config, path)
    assert cfg is None or isinstance(cfg, RunConfig)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.dictionaries(st.sampled_from(["seed", "0_label", "0_pre", "0_post", "0_weight", "0_delay", "1_label"]),
                       arrays, max_size=7))
def test_any_connections_file_is_connections_or_one_line(tmp_path, content):
    from scpg.model.connectivity import Connections

    path = tmp_path / "connections.npz"
    np.savez(path, **content)
    read_or_one_line(Connections.load, path, NET)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.one_of(text, json_values.map(json.dumps)))
def test_any_study_manifest_is_taken_or_refused_in_one_line(tmp_path, content):
    from scpg.studies import check_folder

    out = tmp_path / "study"
    (out / "chunks").mkdir(parents=True, exist_ok=True)
    (out / "chunks" / "a.json").write_text("{}")
    (out / "manifest.json").write_text(content)
    read_or_one_line(check_folder, out, "steps", "f0")
