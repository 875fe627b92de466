"""Backends: one network description, interchangeable simulators."""

from scpg.backends.base import (Backend, RunSeeds, SimulationResult, SpikeData, available_backends, get_backend,
                                register_backend)

__all__ = ["Backend", "RunSeeds", "SimulationResult", "SpikeData", "available_backends", "get_backend",
           "register_backend"]
