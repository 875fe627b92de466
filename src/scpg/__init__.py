"""scpg: an adaptive spiking central pattern generator (Lopez-Osorio et al., the paper).

Describe the network once (:mod:`scpg.model`), drive it with a sensor schedule
(:mod:`scpg.sensors`), simulate it on a backend (:mod:`scpg.backends`) and
measure it (:mod:`scpg.analysis`). The names below are imported on first use,
so that ``import scpg`` (and the command line) start without loading SciPy or a simulator.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: Public name -> module that defines it.
_EXPORTS = {
    "summarize": "scpg.analysis.summary", "SimulationResult": "scpg.results", "SpikeData": "scpg.results",
    "get_backend": "scpg.backends.registry", "available_backends": "scpg.backends.registry",
    "ConfigError": "scpg.errors", "LIFParameters": "scpg.model", "Network": "scpg.model", "Population": "scpg.model",
    "Projection": "scpg.model", "Receptor": "scpg.model", "build_connections": "scpg.instantiation",
    "cpg_ab_network": "scpg.model", "paper_network": "scpg.model", "SensorMapping": "scpg.sensors",
    "Stimulus": "scpg.sensors", "paper_protocol": "scpg.sensors", "parse_stimulus": "scpg.sensors",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'scpg' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
