"""Backends: one network description, interchangeable simulators.

:mod:`~scpg.backends.base` declares what a backend is (protocols, capabilities),
:mod:`~scpg.backends.registry` names them (the ``scpg.backends`` entry points),
:mod:`~scpg.instantiation` draws what every backend is given, and
:mod:`~scpg.backends.replay` runs those draws on the backends that replay them.
"""

from scpg.backends.base import Agreement, Backend, Capabilities, RunSeeds, Session
from scpg.backends.registry import (
                                    BackendSpec,
                                    available_backends,
                                    backend_spec,
                                    backends_with,
                                    capabilities,
                                    get_backend,
                                    register_backend,
)
from scpg.results import SimulationResult, SpikeData

__all__ = ["Agreement", "Backend", "BackendSpec", "Capabilities", "RunSeeds", "Session", "SimulationResult",
           "SpikeData", "available_backends", "backend_spec", "backends_with", "capabilities", "get_backend",
           "register_backend"]
