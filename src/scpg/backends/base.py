"""What every backend returns, how seeds are split, and the backend registry.

Backends are looked up by name (``native``, later ``brian2``, ``nest``, ...);
optional simulators are imported only inside their own module, on first use.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Protocol, Sequence

import numpy as np

from scpg.errors import ConfigError
from scpg.model.connectivity import Connections
from scpg.model.network import Network
from scpg.sensors.schedule import Stimulus


@dataclass(frozen=True)
class RunSeeds:
    """The three independent streams one run seed is split into (``SeedSequence.spawn``)."""

    seed: int
    connectivity: np.random.SeedSequence
    initial_voltage: np.random.SeedSequence
    input_spikes: np.random.SeedSequence

    @classmethod
    def from_seed(cls, seed: int) -> "RunSeeds":
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ConfigError(f"seed = {seed!r} is not allowed; allowed: integers >= 0")
        conn, init, inp = np.random.SeedSequence(int(seed)).spawn(3)
        return cls(int(seed), conn, init, inp)


@dataclass
class SpikeData:
    """Spikes of one network run.

    Attributes
    ----------
    times_ms : spike times in ms (end of the time step in which V crossed threshold).
    senders : cell index in the run's global numbering (see ``slices``).
    slices : population name -> ``(start, stop)`` in the global numbering.
    duration_ms : simulated time in ms.
    """

    times_ms: np.ndarray
    senders: np.ndarray
    slices: dict[str, tuple[int, int]]
    duration_ms: float

    def population(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """``(times_ms, local_index)`` of population ``name``'s spikes."""
        if name not in self.slices:
            raise ConfigError(f"population = {name!r} is unknown; allowed: {', '.join(map(repr, self.slices))}")
        start, stop = self.slices[name]
        sel = (self.senders >= start) & (self.senders < stop)
        return self.times_ms[sel], self.senders[sel] - start

    def size(self, name: str) -> int:
        start, stop = self.slices[name]
        return stop - start

    def count(self, name: str) -> int:
        return len(self.population(name)[0])


@dataclass
class SimulationResult:
    """Spikes plus everything needed to interpret and reproduce them."""

    spikes: SpikeData
    network: Network
    stimulus: Stimulus
    seed: int
    backend: str
    dt: float
    wall_time_s: float = 0.0
    extra: dict = field(default_factory=dict)

    @property
    def duration_ms(self) -> float:
        return self.spikes.duration_ms


class Backend(Protocol):
    """A simulator able to run a :class:`Network` under a :class:`Stimulus`."""

    name: str

    def run(self, network: Network, stimulus: Stimulus, duration_ms: float, seeds: Sequence[int],
            connections: Sequence[Connections] | None = None) -> list[SimulationResult]:
        """Simulate one independent network per seed and return one result per seed."""
        ...


#: name -> (module, class, extra that provides it, constructor options)
_REGISTRY: dict[str, tuple[str, str, str | None, dict]] = {
    "native": ("scpg.backends.native", "NativeBackend", None, {}),
    "brian2": ("scpg.backends.brian", "Brian2Backend", "brian2", {"target": "numpy"}),
    "brian2-cython": ("scpg.backends.brian", "Brian2Backend", "brian2", {"target": "cython"}),
    "brian2-standalone": ("scpg.backends.brian", "Brian2Backend", "brian2", {"target": "cpp_standalone"}),
    "nest": ("scpg.backends.pynn", "PyNNBackend", "nest", {"simulator": "nest"}),
    "neuron": ("scpg.backends.pynn", "PyNNBackend", "neuron", {"simulator": "neuron"}),
    "spinnaker": ("scpg.backends.pynn", "PyNNBackend", "spinnaker", {"simulator": "spiNNaker"}),
    "spinnaker-emulated": ("scpg.backends.spinnaker_emulated", "SpiNNakerEmulatedBackend", None, {}),
}


def register_backend(name: str, module: str, cls: str, extra: str | None = None, **options) -> None:
    """Make a backend available by ``name`` (imported lazily, built with ``options``)."""
    _REGISTRY[name] = (module, cls, extra, options)


def available_backends() -> list[str]:
    return sorted(_REGISTRY)


def get_backend(name: str, **options) -> Backend:
    """Instantiate backend ``name``; a clear one-line error names the extra to install if it is missing."""
    if name not in _REGISTRY:
        raise ConfigError(f"backend = {name!r} is unknown; allowed: {', '.join(map(repr, available_backends()))}")
    module, cls, extra, defaults = _REGISTRY[name]
    try:
        mod = importlib.import_module(module)
    except ImportError as err:
        hint = f"; install it with: pip install 'scpg[{extra}]'" if extra else ""
        raise ConfigError(f"backend = {name!r} is not installed ({err}){hint}") from None
    backend = getattr(mod, cls)(**{**defaults, **options})
    backend.name = name
    return backend


def check_duration(duration_ms, dt: float) -> int:
    """Number of whole time steps in ``duration_ms``; raises on non-positive or non-finite values."""
    from scpg.errors import check_number

    d = check_number("duration_ms", duration_ms, low=0.0, low_open=True, high=1e8)
    return max(1, int(round(d / dt)))


#: Mean rate per cell (Hz) that the spike-memory estimate assumes: well above the model's (5-15 Hz
#: on average, 80 Hz inside a burst), so that a run the estimate admits does fit.
RECORDING_RATE_BOUND_HZ = 100.0
BYTES_PER_SPIKE = 12   # a float64 time and an int32 sender


def check_recording(network, n_networks: int, duration_ms: float) -> None:
    """Refuse a run whose recorded spikes could not fit in memory (estimated at RECORDING_RATE_BOUND_HZ)."""
    from scpg.errors import ConfigError
    from scpg.model.connectivity import memory_limit_bytes

    cells = sum(p.size for p in network.populations)
    need = n_networks * cells * duration_ms * 1e-3 * RECORDING_RATE_BOUND_HZ * BYTES_PER_SPIKE
    limit = memory_limit_bytes()
    if need > limit:
        raise ConfigError(f"duration_ms = {duration_ms:g} records up to {need / 2**30:.3g} GiB of spikes "
                          f"({n_networks} x {cells} cells at up to {RECORDING_RATE_BOUND_HZ:g} Hz); allowed: at "
                          f"most {limit / 2**30:.3g} GiB (80 % of the available memory, or SCPG_MEMORY_LIMIT_GB): "
                          "a shorter run, or several runs")
