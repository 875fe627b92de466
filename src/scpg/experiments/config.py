"""A run configuration: network, stimulus, duration, seed and backend, and its TOML file.

Layout of a config file (every key optional except where a preset is absent)::

    [network]
    preset = "paper"              # start from a preset, then override
    dt = 1.0                      # ms
    [[network.populations]]       # replaces the preset's populations if given
    name = "A"; size = 100; cell_type = "IF_curr_exp"
    parameters = { i_offset = 2.2, tau_refrac = 1.0 }
    [[network.projections]]       # replaces the preset's projections if given
    pre = "A"; post = "B"; probability = 0.75; weight = 1.0; receptor = "inhibitory"; delay = 1.0
    [stimulus]
    spec = "paper-steps"          # or times_ms / values / unit
    mapping = { kind = "linear", rate_at_0v_hz = 0.0, rate_at_5v_hz = 171.0 }
    [run]
    duration_ms = 5000.0; seed = 1; backend = "native"
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from scpg.errors import ConfigError, check_number, check_table
from scpg.flags import option
from scpg.model.io import network_from_dict, network_to_dict, read_toml, write_toml
from scpg.model.network import Network
from scpg.sensors.schedule import Stimulus, paper_protocol


@dataclass(frozen=True)
class RunConfig:
    """Everything one run needs: network, stimulus, duration (ms), seed, backend name."""

    network: Network
    stimulus: Stimulus = field(default_factory=lambda: paper_protocol("paper-steps"))
    duration_ms: float = 5000.0
    seed: int = 1
    backend: str = "native"

    def __post_init__(self) -> None:
        check_number("run.duration_ms", self.duration_ms, low=0.0, low_open=True, high=1e8)
        check_number("run.seed", self.seed, low=0, high=2**63 - 1, integer=True)


def _default(name: str):
    return next(f.default for f in RunConfig.__dataclass_fields__.values() if f.name == name)


def _presets() -> str:
    from scpg.model.presets import PRESETS

    return ", ".join(PRESETS)


def _backends() -> str:
    from scpg.backends.registry import available_backends  # listing them reads every installed package

    return ", ".join(available_backends())


def _mapping_kinds() -> str:
    from scpg.sensors.mapping import MappingKind

    return ", ".join(k.value for k in MappingKind)


@dataclass(frozen=True)
class RunOptions:
    """What ``scpg run`` was asked (its flags, one per field; ``None``: not given).

    ``config`` (a TOML file) or ``preset`` names the network; ``isolate_ab`` selects the preset's
    CPG_AB-alone form (``--preset cpg-ab``); ``i_st`` (nA) and ``population_size`` change A/B and
    the four LIF populations; one of ``sensor_voltage`` (V), ``ref_rate`` (Hz) and ``stimulus`` (a
    schedule) replaces the stimulus; ``sensor_mapping`` names the voltage-to-rate map.
    """

    config: Path | None = field(default=None, metadata=option("TOML run configuration (see docs/model.md)",
                                                              parse=Path))
    preset: str | None = field(default=None, metadata=option(lambda: f"network preset: {_presets()} (default paper)"))
    backend: str | None = field(default=None, metadata=option(
        lambda: f"simulator backend: {_backends()} (default {_default('backend')})"))
    duration_ms: float | None = field(default=None, metadata=option(
        f"simulated time in ms (default {_default('duration_ms'):g})"))
    seed: int | None = field(default=None, metadata=option(
        f"run seed: connectivity, initial V, Poisson input (default {_default('seed')})"))
    sensor_voltage: float | None = field(default=None, metadata=option(
        "constant FSR voltage, 0-5 V", metavar="V", exclusive="stimulus"))
    ref_rate: float | None = field(default=None, metadata=option(
        "constant Ref rate in Hz", metavar="HZ", exclusive="stimulus"))
    stimulus: str | None = field(default=None, metadata=option(
        "schedule: paper-steps (default), paper-random, paper-ramp, constant:5V, steps:0V@0,5V@1000, random:..., "
        "ramp:..., or a CSV file (time_ms,voltage_v | time_ms,rate_hz)", metavar="SPEC-or-FILE", exclusive="stimulus"))
    sensor_mapping: str | None = field(default=None, metadata=option(
        lambda: f"voltage-to-rate map: {_mapping_kinds()} (default linear 0 V -> 0 Hz, 5 V -> 171 Hz)"))
    isolate_ab: bool = field(default=False, metadata=option(
        "simulate CPG_AB alone (the paper's section 3.1.1): the same as --preset cpg-ab"))
    i_st: float | None = field(default=None, metadata=option("bias current of A and B in nA (paper: 2.2)",
                                                             metavar="NA"))
    population_size: int | None = field(default=None, metadata=option("cells per population A, B, P1, P2",
                                                                      metavar="N"))


def config_to_dict(cfg: RunConfig) -> dict:
    return {"network": network_to_dict(cfg.network), "stimulus": cfg.stimulus.to_dict(),
            "run": {"duration_ms": cfg.duration_ms, "seed": cfg.seed, "backend": cfg.backend}}


def config_from_dict(data: dict) -> RunConfig:
    unknown = sorted(set(data) - {"network", "stimulus", "run"})
    if unknown:
        raise ConfigError(f"{unknown[0]} is an unknown section; allowed: network, stimulus, run")
    net = network_from_dict(check_table("network", data.get("network", {"preset": "paper"})))
    cfg = RunConfig(net)
    if "stimulus" in data:
        cfg = replace(cfg, stimulus=Stimulus.from_dict(data["stimulus"]))
    run = dict(check_table("run", data.get("run", {})))
    unknown = sorted(set(run) - {"duration_ms", "seed", "backend"})
    if unknown:
        raise ConfigError(f"run.{unknown[0]} is unknown; allowed: duration_ms, seed, backend")
    return replace(cfg, **run)


def load_config(path: str | Path) -> RunConfig:
    """Read a TOML run configuration; errors name the file and the field."""
    data = read_toml(path)
    try:
        return config_from_dict(data)
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}") from None
    except TypeError as err:
        raise ConfigError(f"{path}: {err}") from None


def save_config(cfg: RunConfig, path: str | Path) -> None:
    """Write ``cfg`` as TOML (``scpg run --config`` reads it back)."""
    write_toml(config_to_dict(cfg), path)
