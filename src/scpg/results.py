"""What a simulation returns: spikes, the draws behind them, timings and the backend's own record.

Every backend, the robot controller and the studies produce these; analysis,
plotting and the robot read them. Nothing here imports a simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from scpg.errors import ConfigError
from scpg.model.connectivity import Connections
from scpg.model.network import Network
from scpg.records import to_json
from scpg.sensors.schedule import Stimulus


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

    def save(self, path, compressed: bool = False) -> None:
        """Write ``spikes.npz``: ``times_ms``, ``senders``, ``populations``, ``slices``, ``duration_ms``.

        Uncompressed by default: the write is a copy of the arrays, far cheaper than simulating
        them (benchmarks/results/write.md); ``compressed`` (zlib) makes the file smaller and
        costs about as much time as the simulation itself.
        """
        write = np.savez_compressed if compressed else np.savez
        write(path, times_ms=self.times_ms, senders=self.senders, populations=np.array(list(self.slices)),
              slices=np.array([self.slices[n] for n in self.slices]), duration_ms=self.duration_ms)

    @classmethod
    def load(cls, path, network: Network | None = None) -> "SpikeData":
        """Read a file written by :meth:`save` (compressed or not), distrusting it: every key, shape, dtype and
        range is checked before anything is allocated from it, and with ``network`` (the run's description)
        the populations and their sizes must be its own. A damaged file is one line naming it and the field."""
        import zipfile

        where = str(path)

        def bad(field: str, why: str) -> ConfigError:
            return ConfigError(f"{where}: {field} {why}")

        try:
            data = np.load(path, allow_pickle=False)
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
            raise ConfigError(f"{where} is not a spikes file ({type(err).__name__}); allowed: a spikes.npz written "
                              "by scpg run") from None
        with data:
            try:
                arrays = {k: data[k] for k in ("times_ms", "senders", "populations", "slices", "duration_ms")}
            except KeyError as err:
                raise bad(str(err.args[0]).strip("'\""), "is missing; allowed: the keys scpg run writes") from None
            except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:   # cut short, pickled data
                raise ConfigError(f"{where} is damaged ({type(err).__name__}); allowed: a spikes.npz written by "
                                  "scpg run") from None
        times, senders, names, slices, duration = (arrays[k] for k in ("times_ms", "senders", "populations",
                                                                       "slices", "duration_ms"))
        if duration.shape != () or duration.dtype.kind not in "fiu" or not np.isfinite(duration) \
                or not 0.0 < float(duration) <= 1e8:
            shown = repr(duration.item()) if duration.shape == () else f"an array of shape {duration.shape}"
            raise bad("duration_ms", f"= {shown[:40]} is not allowed; allowed: a number in (0, 1e8] ms")
        if names.ndim != 1 or names.dtype.kind not in "US" or slices.shape != (names.size, 2) \
                or slices.dtype.kind not in "iu":
            raise bad("populations/slices", "are not one name and one (start, stop) pair per population")
        sl = {str(n): (int(a), int(b)) for n, (a, b) in zip(names, slices)}
        stop = 0
        for name, (a, b) in sl.items():
            if a != stop or b < a:
                raise bad("slices", f"of {name} = ({a}, {b}) is not allowed; allowed: consecutive ranges from 0")
            stop = b
        if network is not None:
            sizes = {p.name: p.size for p in network.populations}
            got = {n: b - a for n, (a, b) in sl.items()}
            if got != sizes:
                raise bad("slices", f"declare {got} cells; allowed: the run's network, {sizes}")
        if times.ndim != 1 or senders.ndim != 1 or times.size != senders.size:
            raise bad("times_ms/senders", f"have shapes {times.shape} and {senders.shape}; allowed: one sender per "
                                          "spike time")
        if times.dtype.kind != "f" or senders.dtype.kind not in "iu":
            raise bad("times_ms/senders", f"are {times.dtype} and {senders.dtype}; allowed: float times, integer "
                                          "senders")
        if times.size:
            if not np.all(np.isfinite(times)) or times.min() < 0.0 or times.max() > float(duration):
                raise bad("times_ms", f"hold a value outside [0, {float(duration):g}] ms (or NaN); allowed: spike "
                                      "times within the run")
            if senders.min() < 0 or senders.max() >= stop:
                raise bad("senders", f"hold a cell outside [0, {stop}); allowed: the populations' cells")
        return cls(times, senders, sl, float(duration))


@dataclass(frozen=True)
class Timings:
    """Seconds of one run (for a batch: of the whole batch): wall-clock time, and the CPU time of the loop.

    ``setup_s`` builds the network, ``run_s`` simulates it, ``total_s`` is both and everything else: all
    three are wall time (``time.perf_counter``). ``run_cpu_s`` is the CPU time the simulation loop took
    (every thread of the process, ``time.process_time``; for Brian 2 standalone, the compiled program's:
    the child process's user + system time, ``resource.getrusage``), so that backends compare like with
    like on a loaded machine, where wall time also counts the waits. ``compile_s`` and ``run_binary_s``
    exist for code-generating backends (Brian 2 standalone; both wall time).
    """

    total_s: float
    setup_s: float | None = None
    run_s: float | None = None
    compile_s: float | None = None
    run_binary_s: float | None = None
    run_cpu_s: float | None = None

    def to_json(self) -> dict:
        """The timings measured (those not measured left out)."""
        return to_json(self, omit_none=True)


@dataclass(frozen=True)
class BackendInfo:
    """What a backend says about one run, written whole into ``summary.json``'s ``backend_info``.

    Attributes
    ----------
    settings : the options the run used (``kernel``, ``target``, ``simulator``, ``input_mode``).
    diagnostics : what the simulator reported (SpiNNaker: cores, data-specification bytes,
        ``spikes_valid``; fixed point: ring-buffer shifts, saturations; NEST: dropped source spikes).
    package, version : the simulator's distribution and version, for provenance.
    """

    settings: Mapping[str, Any] = field(default_factory=dict)
    diagnostics: Mapping[str, Any] = field(default_factory=dict)
    package: str | None = None
    version: str | None = None

    def get(self, key: str, default=None):
        """A setting or diagnostic by name."""
        if key in self.settings:
            return self.settings[key]
        return self.diagnostics.get(key, default)

    def to_json(self) -> dict:
        out = {**self.settings, **self.diagnostics}
        if self.package is not None:
            out["package"] = self.package
            out["version"] = self.version
        return out


class _Connections:
    """The ``connections`` field: the synapses a run used, or a function of no arguments that draws them again.

    A batch of the native engine keeps the function (:func:`scpg.instantiation.run_connections` of the network and
    seed, which every backend draws from) for the synapses it drew itself, 0.8 MB a paper network; the first read
    draws them, the same arrays, and keeps them. Given connections are kept as given.
    """

    def __set_name__(self, owner: type, name: str) -> None:
        self.slot = "_" + name

    def __get__(self, obj: object, owner: type | None = None) -> Connections | None:
        if obj is None:
            return None                               # the field's default
        value = obj.__dict__.get(self.slot)
        if callable(value):
            value = obj.__dict__[self.slot] = value()
        return value

    def __set__(self, obj: object, value: Connections | Callable[[], Connections] | None) -> None:
        obj.__dict__[self.slot] = value


@dataclass
class SimulationResult:
    """Spikes plus everything needed to interpret and reproduce them.

    Attributes
    ----------
    spikes : the spikes, in the lowered network's numbering (LIF cells first, then sources).
    network, stimulus, seed : what was simulated.
    backend : the backend's registered name.
    dt_ms : the integration step (ms).
    wall_time_s : this run's share of the wall time.
    connections : the synapses it used (drawn from the seed or given; a batch's drawn ones are drawn again when
        first read, see :class:`_Connections`).
    timings : wall-clock split of the run.
    info : the backend's settings and diagnostics.
    batch_size : networks simulated together in the call that made this result.
    closed_loop : whether a sensor fed the input back during the run (robot controller).
    neo_blocks : PyNN backends: the Neo blocks per population (dropped across processes).
    """

    spikes: SpikeData
    network: Network
    stimulus: Stimulus
    seed: int
    backend: str
    dt_ms: float
    wall_time_s: float = 0.0
    connections: _Connections = _Connections()
    timings: Timings | None = None
    info: BackendInfo = field(default_factory=BackendInfo)
    batch_size: int = 1
    closed_loop: bool = False
    neo_blocks: dict | None = None

    @property
    def duration_ms(self) -> float:
        return self.spikes.duration_ms

    @property
    def dt(self) -> float:
        """The integration step in ms (``dt_ms``)."""
        return self.dt_ms

    def backend_info(self) -> dict:
        """The summary's ``backend_info``: settings, diagnostics, provenance and timings."""
        out = self.info.to_json()
        if self.timings is not None:
            out["timings"] = self.timings.to_json()
        return out
