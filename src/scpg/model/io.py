"""Network descriptions as dicts and TOML: the ``[network]`` table of a run configuration.

The whole file's layout (``[network]``, ``[stimulus]``, ``[run]``) is in :mod:`scpg.experiments.config`.
"""

from __future__ import annotations

import tomllib
from dataclasses import fields
from pathlib import Path

import tomli_w

from scpg.errors import ConfigError, check_input_file, check_table
from scpg.model.network import CellType, Network, Population, Projection
from scpg.model.parameters import LIFParameters
from scpg.model.presets import preset
from scpg.records import to_json


def network_to_dict(net: Network) -> dict:
    pops = []
    for p in net.populations:
        d = {"name": p.name, "size": p.size, "cell_type": p.cell_type.value}
        if p.parameters is not None:
            d["parameters"] = to_json(p.parameters)
        pops.append(d)
    projs = [{"pre": q.pre, "post": q.post, "probability": q.probability, "weight": q.weight,
              "receptor": q.receptor.value, "delay": q.delay, "allow_self_connections": q.allow_self_connections}
             for q in net.projections]
    out = {"name": net.name, "dt": net.dt, "initial_voltage": net.initial_voltage.value,
           "populations": pops, "projections": projs}
    if net.sensor_population is not None:
        out["sensor_population"] = net.sensor_population
    return out


def network_from_dict(data: dict) -> Network:
    data = dict(data)
    allowed = {"preset", "name", "dt", "initial_voltage", "sensor_population", "populations", "projections"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigError(f"network.{unknown[0]} is unknown; allowed: {', '.join(sorted(allowed))}")
    base = preset(data.pop("preset")) if "preset" in data else None
    if base is None and ("populations" not in data):
        raise ConfigError("network.populations is missing; allowed: a list of populations, or network.preset")
    pops = base.populations if base else ()
    if "populations" in data:
        pops = tuple(_population(check_table(f"network.populations[{k}]", d, "a table of name, size, cell_type"), k)
                     for k, d in enumerate(_array("network.populations", data.pop("populations"))))
    projs = base.projections if base else ()
    if "projections" in data:
        projs = tuple(_projection(check_table(f"network.projections[{k}]", d, "a table of pre, post, probability, weight, receptor"), k)
                      for k, d in enumerate(_array("network.projections", data.pop("projections"))))
    kwargs = {k: data[k] for k in ("name", "dt", "initial_voltage") if k in data}
    sensor = data.get("sensor_population", base.sensor_population if base else
                      next((p.name for p in pops if p.is_source), None))
    return Network(pops, projs, sensor_population=sensor, **kwargs)


def _array(field: str, value) -> list:
    """``value`` if it is an array (of tables), else a :class:`ConfigError` naming ``field``."""
    if not isinstance(value, list):
        raise ConfigError(f"{field} = {value!r} is not an array; allowed: an array of tables ([[{field[8:]}]])")
    return value


def _population(d: dict, k: int) -> Population:
    allowed = {"name", "size", "cell_type", "parameters"}
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise ConfigError(f"network.populations[{k}].{unknown[0]} is unknown; allowed: {', '.join(sorted(allowed))}")
    for key in ("name", "size"):
        if key not in d:
            raise ConfigError(f"network.populations[{k}].{key} is missing")
    cell = d.get("cell_type", CellType.IF_CURR_EXP.value)
    params = None
    if cell == CellType.IF_CURR_EXP.value:
        params = LIFParameters.from_json(d.get("parameters", {}), f"populations.{d['name']}.parameters")
    elif "parameters" in d and cell in {c.value for c in CellType}:     # an unknown type: the Population names it
        raise ConfigError(f"network.populations[{k}].parameters is not allowed for cell_type {cell!r}")
    return Population(d["name"], d["size"], cell, params)


def _projection(d: dict, k: int) -> Projection:
    names = [f.name for f in fields(Projection)]
    unknown = sorted(set(d) - set(names))
    if unknown:
        raise ConfigError(f"network.projections[{k}].{unknown[0]} is unknown; allowed: {', '.join(names)}")
    for key in ("pre", "post", "probability", "weight", "receptor"):
        if key not in d:
            raise ConfigError(f"network.projections[{k}].{key} is missing")
    return Projection(**d)


def load_network(path: str | Path) -> Network:
    """Read a network description from the ``[network]`` table of a TOML file."""
    return network_from_dict(check_table("network", read_toml(path).get("network", {"preset": "paper"})))


def read_toml(path: str | Path) -> dict:
    """A TOML file as a dict; errors name the file (missing, not TOML, not text, empty)."""
    path = Path(path)
    check_input_file("config", path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML ({err})") from None
    except RecursionError:                 # arrays or tables nested thousands deep
        raise ConfigError(f"{path}: nested too deep for a configuration; allowed: the tables of a run "
                          "configuration (docs/model.md)") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not text; allowed: a TOML file (scpg run writes one: config.toml)") from None
    if not data:
        raise ConfigError(f"{path}: the file is empty, so it would run the defaults silently; allowed: a "
                          "configuration with at least one table (e.g. [network] preset = \"paper\")")
    return data


def write_toml(data: dict, path: str | Path) -> None:
    """Write ``data`` as TOML (``None`` values left out)."""
    Path(path).write_text(tomli_w.dumps(drop_none(data)))


def drop_none(x):
    if isinstance(x, dict):
        return {k: drop_none(v) for k, v in x.items() if v is not None}
    if isinstance(x, list):
        return [drop_none(v) for v in x]
    return x
