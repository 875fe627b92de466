"""scpg: an adaptive spiking central pattern generator (Lopez-Osorio et al.)."""

__version__ = "0.1.0"
