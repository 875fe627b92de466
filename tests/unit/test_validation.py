"""Invalid descriptions are refused with the field, the value and the allowed range."""

import math

import pytest

from scpg.errors import ConfigError
from scpg.experiments.config import RunConfig, config_from_dict, load_config, save_config
from scpg.model import LIFParameters, Network, Population, Projection, Receptor, paper_network
from scpg.model.parameters import units


@pytest.mark.parametrize("field, value, allowed", [
    ("tau_m", -1.0, "(0, 100000]"),
    ("cm", 0.0, "(0, 100000]"),
    ("tau_refrac", -0.5, "[0, 100000]"),
    ("v_rest", float("nan"), "[-10000, 10000]"),
])
def test_lif_parameter_errors_name_field_value_and_range(field, value, allowed):
    with pytest.raises(ConfigError) as err:
        LIFParameters(**{field: value})
    msg = str(err.value)
    assert field in msg and allowed in msg
    assert ("nan" in msg) if math.isnan(value) else (repr(value) in msg)


def test_threshold_must_exceed_reset():
    with pytest.raises(ConfigError, match="v_thresh = -60.0 must be above v_reset"):
        LIFParameters(v_thresh=-60.0)


@pytest.mark.parametrize("p", [-0.1, 1.5])
def test_probability_outside_unit_interval(p):
    with pytest.raises(ConfigError, match=r"projections.A->A.probability = .* allowed: \[0, 1\]"):
        Projection("A", "A", p, 1.0, Receptor.EXCITATORY)


def test_unknown_population_in_projection_is_named():
    with pytest.raises(ConfigError, match="'C' is an unknown population; allowed: 'A'"):
        Network((Population("A", 10),), (Projection("A", "C", 0.5, 1.0, "excitatory"),), sensor_population=None)


def test_unknown_receptor():
    with pytest.raises(ConfigError, match="receptor = 'gaba'"):
        Projection("A", "A", 0.5, 1.0, "gaba")


def test_every_parameter_has_a_unit():
    assert units() == {"v_rest": "mV", "v_reset": "mV", "v_thresh": "mV", "tau_m": "ms", "cm": "nF",
                       "tau_syn_E": "ms", "tau_syn_I": "ms", "tau_refrac": "ms", "i_offset": "nA"}


def test_paper_preset_holds_table_1():
    net = paper_network()
    a = net.population("A").parameters
    assert (a.v_rest, a.v_reset, a.v_thresh, a.tau_m, a.cm, a.tau_syn_E, a.tau_syn_I, a.i_offset) == \
        (-55.0, -55.0, 15.0, 6.0, 0.1875, 5.0, 8.75, 2.2)
    assert net.population("P1").parameters.i_offset == 0.0
    assert [p.size for p in net.populations] == [100, 100, 100, 100, 50]
    probs = {(p.pre, p.post, p.receptor.value): p.probability for p in net.projections}
    assert probs[("A", "A", "excitatory")] == 0.25 and probs[("A", "A", "inhibitory")] == 0.75
    assert probs[("A", "B", "inhibitory")] == 0.75 and probs[("P2", "A", "excitatory")] == 0.25


def test_toml_roundtrip(tmp_path):
    cfg = RunConfig(paper_network(), duration_ms=1234.0, seed=9)
    save_config(cfg, tmp_path / "c.toml")
    back = load_config(tmp_path / "c.toml")
    assert back.network == cfg.network
    assert back.stimulus.times_ms == cfg.stimulus.times_ms and back.stimulus.values == cfg.stimulus.values
    assert (back.duration_ms, back.seed) == (1234.0, 9)


def test_toml_errors_name_file_and_field(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('[network]\npreset = "paper"\n[[network.populations]]\nname = "A"\nsize = 10\n'
                 '[network.populations.parameters]\ntau_m = -3.0\n')
    with pytest.raises(ConfigError, match=r"bad.toml: populations.A.parameters.tau_m = -3.0"):
        load_config(f)
    f.write_text("[run]\nduration_ms = -5\n")
    with pytest.raises(ConfigError, match=r"run.duration_ms = -5"):
        load_config(f)
    f.write_text("[run]\nspeed = 1\n")
    with pytest.raises(ConfigError, match="run.speed is unknown"):
        load_config(f)


def test_negative_duration_refused():
    with pytest.raises(ConfigError, match="duration_ms"):
        config_from_dict({"run": {"duration_ms": -1.0}})
