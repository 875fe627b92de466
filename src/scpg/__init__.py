"""scpg: an adaptive spiking central pattern generator (Lopez-Osorio et al., the paper).

Describe the network once (:mod:`scpg.model`), drive it with a sensor schedule
(:mod:`scpg.sensors`), simulate it on a backend (:mod:`scpg.backends`) and
measure it (:mod:`scpg.analysis`).
"""

__version__ = "0.1.0"

from scpg.analysis.summary import summarize  # noqa: E402
from scpg.backends.base import SimulationResult, get_backend  # noqa: E402
from scpg.errors import ConfigError  # noqa: E402
from scpg.model import (LIFParameters, Network, Population, Projection, Receptor, build_connections,  # noqa: E402
                        cpg_ab_network, paper_network)
from scpg.sensors import SensorMapping, Stimulus, paper_protocol, parse_stimulus  # noqa: E402

__all__ = ["__version__", "summarize", "SimulationResult", "get_backend", "ConfigError", "LIFParameters",
           "Network", "Population", "Projection", "Receptor", "build_connections", "cpg_ab_network",
           "paper_network", "SensorMapping", "Stimulus", "paper_protocol", "parse_stimulus"]
