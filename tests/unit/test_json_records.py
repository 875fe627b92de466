"""The one conversion between records and JSON (scpg.records): round trips, and refusals that name the key."""

import json
from dataclasses import dataclass

import pytest

from scpg.errors import ConfigError
from scpg.experiments.calibration import Settings
from scpg.model.parameters import LIFParameters
from scpg.records import from_json, to_json
from scpg.robot.control.config import ControllerConfig, ReflexParameters, SensorChain
from scpg.sensors.mapping import MappingKind, SensorMapping


@pytest.mark.parametrize("record", [LIFParameters(), SensorMapping(kind=MappingKind.PAPER_EQ4), Settings.quick(),
                                    ReflexParameters(stumble=False), SensorChain(feet=("LF", "RH"), rate_hz=50.0)])
def test_a_record_goes_to_json_and_comes_back_equal(record):
    data = json.loads(json.dumps(to_json(record)))       # through a file's text: tuples are lists, enums values
    assert from_json(type(record), data) == record


def test_nested_records_enums_and_tuples_come_back_typed():
    cfg = ControllerConfig(seed=3, reflexes=ReflexParameters(), sensors=SensorChain(mapping=SensorMapping(
        kind=MappingKind.PAPER_EQ4), feet=("LF",)))
    data = to_json(cfg)
    assert data["sensors"]["mapping"]["kind"] == "paper-eq4" and data["reflexes"]["stumble_window"] == [0.15, 0.75]
    back = from_json(ControllerConfig, json.loads(json.dumps(data)))
    assert back == cfg and isinstance(back.sensors.feet, tuple) and back.sensors.mapping.kind is MappingKind.PAPER_EQ4


def test_bad_input_is_one_line_naming_the_key():
    with pytest.raises(ConfigError, match=r"^populations\.A\.parameters\.tau_x is not an IF_curr_exp parameter; "
                                          r"allowed: cm, "):
        LIFParameters.from_json({"tau_x": 1.0}, "populations.A.parameters")
    with pytest.raises(ConfigError, match=r"^parameters\.tau_m = -1"):
        LIFParameters.from_json({"tau_m": -1.0})
    with pytest.raises(ConfigError, match=r"^settings\.legs = 'abc' is not a list; allowed: a list"):
        Settings.from_dict({"legs": "abc"})
    with pytest.raises(ConfigError, match=r"^SensorMapping\.kind = 'cubic' is not allowed; allowed: 'linear'"):
        from_json(SensorMapping, {"kind": "cubic"})
    with pytest.raises(ConfigError, match=r"^ControllerConfig\.sensors = 3 is not a table"):
        from_json(ControllerConfig, {"sensors": 3})


@dataclass(frozen=True)
class Node:
    child: "Node | None" = None


def test_a_document_nested_past_the_bound_is_refused_not_recursed():
    deep: dict = {}
    cur = deep
    for _ in range(100):
        cur["child"] = {}
        cur = cur["child"]
    with pytest.raises(ConfigError, match="nested deeper than 32"):
        from_json(Node, deep)
