"""What a backend is: the declared protocols, its capabilities, how seeds are split, common checks.

A *backend* runs a :class:`~scpg.model.network.Network` under a
:class:`~scpg.sensors.schedule.Stimulus` (:class:`Backend`); one that *streams*
also opens a :class:`Session` that advances a few steps at a time at the sensor
rate of the moment (the robot controller, ``scpg live``). What a backend can do
is declared once, in its :class:`Capabilities` (see :mod:`scpg.backends.registry`),
and everything that needs to know (process isolation, the robot controller, the
CLI's choices, provenance, the conformance tests) asks that record.

Engines take Ref *rates* (Hz) only: the sensor's voltage-to-rate map is applied at
the edge, by the stimulus or the controller, never inside an engine.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence, runtime_checkable

import numpy as np

from scpg.errors import ConfigError
from scpg.instantiation import RunSeeds, check_duration, check_recording
from scpg.model.connectivity import Connections
from scpg.model.network import Network
from scpg.results import BackendInfo, SimulationResult, SpikeData
from scpg.sensors.schedule import Stimulus

__all__ = ["Agreement", "Backend", "BackendBase", "Capabilities", "CheckedRun", "RunSeeds", "Session", "SimulationResult",
           "SpikeData", "check_duration", "check_recording", "check_run"]


@dataclass(frozen=True)
class Agreement:
    """How closely a backend reproduces the built-in engine given the same draws (conformance-tested).

    ``identical``: the same spikes, spike for spike. Otherwise at least ``shared_fraction`` of
    the spikes coincide within ``tolerance_ms``, a regularly firing cell's rate is within
    ``rate_rel`` (relative) of the exact one, and the reason is ``reason``.
    """

    identical: bool = True
    shared_fraction: float = 1.0
    tolerance_ms: float = 0.0
    rate_rel: float = 0.0
    reason: str = ""


@dataclass(frozen=True)
class Capabilities:
    """What a backend can do, declared once.

    Attributes
    ----------
    streams : ``open(network, seeds)`` returns a :class:`Session` (closed loop).
    process_global_state : the simulator keeps one state per process (NEST's kernel, NEURON's
        ``h``, sPyNNaker's data view, Brian 2's standalone device): runs go to a fresh process.
    supported_dt_ms : the time steps it runs (ms); ``None``: any.
    batched_rates : ``run(..., rates_hz=(B, steps))`` gives every network of a batch its own rates.
    resets_state : its sessions have ``reset_state()``: V back to rest, no synaptic current, no spike in
        flight (the robot's lock guard resets the network with it).
    package : the distribution that provides the simulator (its version goes into the summary).
    extra : ``pip install 'scpg[extra]'`` installs it; ``None``: always there.
    returns_spikes : whether runs return the network's spikes (a virtual SpiNNaker board does not).
    agreement : how closely it follows the built-in engine on the same draws.
    """

    streams: bool = False
    process_global_state: bool = False
    supported_dt_ms: tuple[float, ...] | None = None
    batched_rates: bool = False
    resets_state: bool = False
    package: str | None = None
    extra: str | None = None
    returns_spikes: bool = True
    agreement: Agreement = Agreement()

    def check_dt(self, name: str, dt: float) -> None:
        """Refuse a time step the backend does not run, naming the allowed ones."""
        allowed = self.supported_dt_ms
        if allowed is not None and not any(abs(dt - a) < 1e-12 for a in allowed):
            raise ConfigError(f"dt = {dt!r} ms is not supported by {name}; "
                              f"allowed: {', '.join(f'{a:g}' for a in allowed)} ms")


@runtime_checkable
class Session(Protocol):
    """A batch of networks advanced a few steps at a time (closed loop).

    ``advance(n_steps, rate_hz)`` simulates ``n_steps`` steps with the sensor population
    at ``rate_hz`` (Hz: a scalar, one per network (B,), or per network and step (B, n_steps);
    ``None``: silent) and returns uint8 spikes (B, n_steps, cells + sources) in the lowered
    numbering (``slices``). ``advance(n_steps, source_rates_hz=r)`` gives each source cell its own rate for
    the chunk (:func:`~scpg.instantiation.source_rates_hz`: a leg's own sensor population), with the draws
    of the scalar rate: equal rates, the same spikes. ``warm_up()`` loads whatever the first ``advance`` would compile,
    without changing the state, so that a real-time loop starts on time.
    """

    network: Network
    connections: list[Connections]

    @property
    def slices(self) -> dict[str, tuple[int, int]]: ...

    @property
    def t_ms(self) -> float: ...

    @property
    def n_networks(self) -> int: ...

    def advance(self, n_steps: int, rate_hz=None, source_rates_hz=None) -> np.ndarray: ...

    def warm_up(self) -> None: ...


@runtime_checkable
class Backend(Protocol):
    """A simulator able to run a :class:`Network` under a :class:`Stimulus`.

    ``run`` simulates one independent network per seed (its own synapses, initial voltages and
    Poisson input, all from :class:`RunSeeds`; ``connections`` given per seed replace the drawn
    synapses) and returns one :class:`SimulationResult` per seed. ``name`` and ``capabilities``
    are set by the registry.
    """

    name: str
    capabilities: Capabilities

    def run(self, network: Network, stimulus: Stimulus | None, duration_ms: float, seeds: Sequence[int],
            connections: Sequence[Connections] | None = None) -> list[SimulationResult]: ...


class BackendBase:
    """Shared plumbing: the registered name and capabilities, and the provenance record."""

    name: str = "backend"
    capabilities: Capabilities = Capabilities()

    def backend_info(self, settings: dict | None = None, diagnostics: dict | None = None) -> BackendInfo:
        """A :class:`~scpg.results.BackendInfo` with this backend's package and its version."""
        package = self.capabilities.package
        return BackendInfo(settings or {}, diagnostics or {}, package, package_version(package) if package else None)


def package_version(package: str) -> str | None:
    """Installed version of distribution ``package`` (None if it is not installed); this package's own
    version without reading the installed distributions (the built-in engines' runs ask for it)."""
    if package == "scpg":
        from scpg import __version__

        return __version__
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(package)
    except PackageNotFoundError:
        return None


@dataclass(frozen=True)
class CheckedRun:
    """A run that :func:`check_run` has passed: the stimulus resolved (silence where none was given), its
    number of steps, the seeds and the connections given (one per seed, or None). The layers below take it
    and check none of this again."""

    network: Network
    stimulus: Stimulus
    duration_ms: float
    n_steps: int
    seeds: tuple[int, ...]
    connections: tuple[Connections, ...] | None


def check_run(backend: Backend, network: Network, stimulus: Stimulus | None, duration_ms: float,
              seeds: Sequence[int], connections: Sequence[Connections] | None) -> CheckedRun:
    """The checks every ``run`` makes, once, and the :class:`CheckedRun` they give.

    The time step is one the backend runs, the stimulus is resolved at it, there is a seed,
    given connections come one per seed, and the recorded spikes fit in memory.
    """
    from scpg.sensors.schedule import constant

    backend.capabilities.check_dt(backend.name, network.dt)
    stimulus = stimulus or constant(0.0)
    stimulus.check_resolution(network.dt)
    if not len(seeds):
        raise ConfigError("seeds = [] is not allowed; allowed: at least one seed")
    if connections is not None and len(connections) != len(seeds):
        raise ConfigError(f"connections has {len(connections)} entries for {len(seeds)} seeds; "
                          "allowed: one per seed")
    n_steps = check_duration(duration_ms, network.dt)
    check_recording(network, len(seeds), n_steps * network.dt)
    return CheckedRun(network, stimulus, duration_ms, n_steps, tuple(seeds),
                      None if connections is None else tuple(connections))
