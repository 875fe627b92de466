"""Backend-free model description: cells, populations, projections, presets, TOML."""

from scpg.model.connectivity import ConnectionList, Connections
from scpg.model.io import load_network
from scpg.model.network import CellType, InitialVoltage, Network, Population, Projection, Receptor
from scpg.model.parameters import LIFParameters
from scpg.model.presets import cpg_ab_network, paper_network, preset

__all__ = ["ConnectionList", "Connections", "load_network",
           "CellType", "InitialVoltage", "Network", "Population", "Projection", "Receptor", "LIFParameters",
           "cpg_ab_network", "paper_network", "preset"]
