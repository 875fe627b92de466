"""A run's spikes in the field's own formats: Neo (what PyNN's ``get_data()`` returns, what Elephant
reads; written as NIX, which holds data only) and NWB (what DANDI shares, what nwbinspector checks, what
pynwb and Neo's ``NWBIO`` read).

Both hold the same things (:class:`RunRecord`): one spike train per cell, grouped by population
(NWB ``Units`` with ``population`` and ``cell`` columns; one Neo ``Group`` per population), the
Ref rate (Hz) and the sensor voltage (V) as time series sampled every millisecond, the resolved
configuration (TOML), seed, backend and versions as metadata, and the connection lists as a table
(NWB ``DynamicTable`` ``connections`` in the ``misc`` processing module; Neo annotations keep
their counts only, Neo has no table). Times: ms in scpg, s in NWB and Neo (their convention).

The packages are optional (``pip install 'scpg[formats]'``); each is imported only here, and a
missing one is one line naming the extra.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from scpg import __version__
from scpg.errors import ConfigError, check_input_file
from scpg.instantiation import run_connections
from scpg.model.connectivity import Connections
from scpg.results import SpikeData
from scpg.sensors.schedule import Stimulus, Unit

#: ``--format`` values of ``scpg run`` and ``--to`` values of ``scpg convert``, and the files they write.
SPIKE_FORMATS = {"nwb": "spikes.nwb", "neo": "spikes.nix"}
#: Sampling interval of the Ref-rate and sensor-voltage series, ms.
SIGNAL_STEP_MS = 1.0


@dataclass(frozen=True)
class RunRecord:
    """What a run's files hold, read from a run folder or given by a fresh run."""

    spikes: SpikeData
    stimulus: Stimulus
    connections: Connections | None
    config_toml: str
    seed: int
    backend: str
    network_name: str
    dt_ms: float

    @classmethod
    def from_folder(cls, folder: str | Path) -> "RunRecord":
        """A run folder written by ``scpg run`` (``spikes.npz``, ``config.toml``, and ``connections.npz`` if it
        was asked for: without it, the synapses are drawn again from the configuration's network and seed, which
        gives the run's own)."""
        from scpg.experiments.config import load_config

        folder = Path(folder)
        for name in ("spikes.npz", "config.toml"):
            if not (folder / name).is_file():
                raise ConfigError(f"run folder = {str(folder)!r} has no {name}; allowed: a folder written by scpg run")
        cfg = load_config(folder / "config.toml")
        conn = folder / "connections.npz"
        return cls(SpikeData.load(folder / "spikes.npz", cfg.network), cfg.stimulus,
                   Connections.load(conn, cfg.network) if conn.is_file() else run_connections(cfg.network, cfg.seed),
                   (folder / "config.toml").read_text(), cfg.seed, cfg.backend, cfg.network.name, cfg.network.dt)

    def signals(self) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """``(t_ms, ref_rate_hz, sensor_v or None)`` every :data:`SIGNAL_STEP_MS` over the run."""
        t = np.arange(0.0, self.spikes.duration_ms, SIGNAL_STEP_MS)
        rate = np.asarray(self.stimulus.rate_hz_at(t), float)
        volts = None
        if self.stimulus.unit is Unit.VOLT:
            volts = np.asarray(self.stimulus.values, float)[np.searchsorted(self.stimulus.times_ms, t, side="right") - 1]
        return t, rate, volts

    def trains(self):
        """``(population, cell, spike times in ms)`` for every cell, populations in numbering order."""
        s = self.spikes
        order = np.argsort(s.senders, kind="stable")
        senders, times = s.senders[order], s.times_ms[order]
        bounds = np.searchsorted(senders, np.arange(max(b for _, b in s.slices.values()) + 1))
        for name, (lo, hi) in s.slices.items():
            for cell in range(lo, hi):
                yield name, cell - lo, times[bounds[cell]:bounds[cell + 1]]

    def provenance(self) -> dict:
        from scpg.backends.base import package_version

        return {"scpg_version": __version__, "seed": self.seed, "backend": self.backend, "network": self.network_name,
                "duration_ms": self.spikes.duration_ms,
                "stimulus": self.stimulus.spec, "versions": {p: package_version(p) for p in ("numpy", "neo", "pynwb")}}


def _need(module: str):
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as err:
        raise ConfigError(f"format needs {module.split('.')[0]} ({err}); install it with: "
                          "pip install 'scpg[formats]'") from None


def to_neo(record: RunRecord):
    """A Neo ``Block``: one ``Segment`` with every cell's ``SpikeTrain`` (s; annotated with its ``population``
    and ``cell``) and the two signals, one ``Group`` per population holding its trains; provenance (JSON), the
    configuration (TOML) and the synapse counts per projection (JSON) as string annotations, which every Neo
    IO keeps as they are (NIX turns a dict annotation into a list of its keys)."""
    neo = _need("neo")
    import quantities as pq

    duration_s = record.spikes.duration_ms * 1e-3
    block = neo.Block(name=f"scpg {record.network_name}", file_origin="scpg",
                      **{"scpg": json.dumps(record.provenance()), "config_toml": record.config_toml})
    seg = neo.Segment(name="run")
    block.segments.append(seg)
    groups: dict[str, Any] = {}
    for pop, cell, times in record.trains():
        st = neo.SpikeTrain(times * 1e-3 * pq.s, t_start=0.0 * pq.s, t_stop=duration_s * pq.s,
                            name=f"{pop}[{cell}]", population=pop, cell=int(cell))
        seg.spiketrains.append(st)
        if pop not in groups:
            groups[pop] = neo.Group(name=pop)
            block.groups.append(groups[pop])
        groups[pop].add(st)
    t, rate, volts = record.signals()
    period = SIGNAL_STEP_MS * 1e-3 * pq.s
    seg.analogsignals.append(neo.AnalogSignal(rate[:, None] * pq.Hz, sampling_period=period, name="ref_rate"))
    if volts is not None:
        seg.analogsignals.append(neo.AnalogSignal(volts[:, None] * pq.V, sampling_period=period, name="sensor_voltage"))
    if record.connections is not None:
        block.annotate(synapses=json.dumps({c.projection.label + f"#{k}": len(c)
                                            for k, c in enumerate(record.connections)}))
    return block


#: Suffixes :func:`read_neo` reads: NIX (HDF5, data only) and Neo's ``PickleIO`` (runs code; ``allow_pickle``).
NEO_SUFFIXES = (".nix", ".pkl", ".pickle")


def _neo_suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in NEO_SUFFIXES:
        raise ConfigError(f"Neo file = {str(path)!r} has suffix {path.suffix!r}; allowed: "
                          f"{', '.join(NEO_SUFFIXES)} (NIX, or an older scpg's pickle)")
    return suffix


def write_neo(record: RunRecord, path: str | Path) -> Path:
    """Write :func:`to_neo` as NIX through Neo's ``NixIO`` (``.nix``, what ``--format neo`` writes), or, for a
    ``.pkl`` path, through Neo's ``PickleIO`` as scpg did before (reading that back needs ``allow_pickle``).

    NIX keeps a few HDF5 objects per spike train: writing costs about 0.03-0.05 s per cell (the paper's 450
    cells, 15-25 s), whatever the duration."""
    neo = _need("neo")
    path = Path(path)
    if _neo_suffix(path) == ".nix":
        _need("nixio")
        io = neo.io.NixIO(str(path), mode="ow")
        try:
            io.write_block(to_neo(record))
        finally:
            io.close()
    else:
        neo.io.PickleIO(str(path)).write_block(to_neo(record))
    return path


def read_neo(path: str | Path, allow_pickle: bool = False):
    """The Neo ``Block`` of a file written by :func:`write_neo`: NIX (``.nix``), or a pickle (``.pkl``) only
    with ``allow_pickle=True``, since unpickling runs whatever code the file holds: open pickles you made."""
    neo = _need("neo")
    path = Path(path)
    if _neo_suffix(path) != ".nix":
        if not allow_pickle:
            raise ConfigError(f"Neo file = {str(path)!r} is a pickle, and unpickling runs code from the file; "
                              "allowed: read_neo(path, allow_pickle=True) for a file you trust, or write NIX "
                              "(scpg convert FOLDER --to neo) or NWB (--to nwb)")
        check_input_file("Neo file", path)
        return neo.io.PickleIO(str(path)).read_block()
    nixio = _need("nixio")
    check_input_file("Neo file", path)
    try:
        io = neo.io.NixIO(str(path), mode="ro")
    except (OSError, RuntimeError, ValueError, KeyError, nixio.exceptions.InvalidFile) as err:
        why = getattr(err, "message", None) or str(err) or type(err).__name__
        raise ConfigError(f"Neo file = {str(path)!r} cannot be read as NIX ({why.splitlines()[0]})") from None
    try:
        return io.read_block()
    finally:
        io.close()


#: How :func:`to_nwb` stores the large datasets (spike times, signals, the synapse table): gzip after HDF5's
#: byte shuffle, which puts the similar high bytes of neighbouring numbers together. Lossless: read back as written.
NWB_COMPRESSION = {"compression": "gzip", "compression_opts": 4, "shuffle": True}


def _gzip(data):
    from hdmf.backends.hdf5.h5_utils import H5DataIO

    return H5DataIO(np.asarray(data), **NWB_COMPRESSION)


def to_nwb(record: RunRecord, session_start_time=None, experimenter: str | list[str] | None = None):
    """An ``NWBFile``: ``Units`` (spike times in s, ``population`` and ``cell`` columns, the run as each unit's
    observation interval), the Ref rate and the sensor voltage as stimulus ``TimeSeries``, the connection lists
    as a table, provenance and configuration in the file's description fields; the large datasets compressed.

    ``experimenter`` (``"Last, First"``, or a list of them): who ran it (nwbinspector suggests one); none by
    default. ``keywords`` are left out: pynwb reads them back as an ``hdmf`` ``StrDataset``, which Neo's
    ``NWBIO`` (0.14) copies into a ``Block`` annotation, a type Neo refuses (``ValueError: Invalid
    annotation``): a file with keywords cannot be read by Neo (pynwb gives ``experimenter`` back as a tuple,
    which Neo takes)."""
    pynwb = _need("pynwb")
    from datetime import datetime, timezone
    from uuid import NAMESPACE_URL, uuid5

    from hdmf.backends.hdf5.h5_utils import H5DataIO
    from hdmf.common import DynamicTable, ElementIdentifiers, VectorData

    prov = record.provenance()
    people = {} if experimenter is None else {"experimenter": [experimenter] if isinstance(experimenter, str)
                                                              else list(experimenter)}
    # No keywords=: Neo's NWBIO cannot read a file that has them (the docstring says why).
    nwb = pynwb.NWBFile(
        session_description=f"scpg simulation of the adaptive spiking CPG ({record.network_name}) under "
                            f"{record.stimulus.spec or 'a stimulus'}",
        identifier=str(uuid5(NAMESPACE_URL, f"scpg:{json.dumps(prov, sort_keys=True)}:{record.spikes.times_ms.size}")),
        session_start_time=session_start_time or datetime.now(timezone.utc),
        institution="scpg (simulation)", lab="scpg",
        experiment_description="Lopez-Osorio et al., neuromorphic adaptive spiking CPG: a simulated network run",
        notes=json.dumps(prov), source_script=record.config_toml, source_script_file_name="config.toml",
        data_collection=f"simulated by scpg {__version__} on backend {record.backend}, seed {record.seed}", **people)
    # A simulation has no animal; DANDI's subject fields are filled as for one that is made, not born: NCBI's
    # "synthetic construct" (taxon 32630), age 0 days (the network starts with the run), sex unknown.
    nwb.subject = pynwb.file.Subject(subject_id=f"scpg-{record.network_name}-seed{record.seed}",
                                     description="a simulated spiking network (no animal): the paper's sCPG",
                                     species="http://purl.obolibrary.org/obo/NCBITaxon_32630", age="P0D", sex="U")
    nwb.units = pynwb.misc.Units(name="units", description="every simulated cell, one unit each",
                                 resolution=record.dt_ms * 1e-3)     # spike times lie on the time step's grid
    nwb.add_unit_column(name="population", description="the sCPG population the cell belongs to")
    nwb.add_unit_column(name="cell", description="the cell's index within its population")
    # Each cell is observed for the whole run; Neo's NWBIO takes a train's t_start/t_stop from here (and fails
    # without it: KeyError 'obs_intervals').
    observed = [[0.0, record.spikes.duration_ms * 1e-3]]
    for pop, cell, times in record.trains():
        nwb.add_unit(spike_times=times * 1e-3, population=pop, cell=int(cell), obs_intervals=observed)
    nwb.units.spike_times.set_data_io(H5DataIO, NWB_COMPRESSION)
    t, rate, volts = record.signals()
    rate_hz = 1.0 / (SIGNAL_STEP_MS * 1e-3)
    nwb.add_stimulus(pynwb.TimeSeries(name="ref_rate", data=_gzip(rate), unit="Hz", rate=rate_hz,
                                      starting_time=0.0, description="rate of the Ref Poisson population"))
    if volts is not None:
        nwb.add_stimulus(pynwb.TimeSeries(name="sensor_voltage", data=_gzip(volts), unit="V", rate=rate_hz,
                                          starting_time=0.0, description="the FSR sensor voltage (0-5 V)"))
    if record.connections is not None:
        module = nwb.create_processing_module(name="misc", description="the simulated network's projections "
                                                                           "and every synapse of the run")
        lists = list(record.connections)
        projections = {"pre_population": [c.projection.pre for c in lists],
                       "post_population": [c.projection.post for c in lists],
                       "receptor": [c.projection.receptor.value for c in lists],
                       "probability": [c.projection.probability for c in lists]}
        described = {"pre_population": "presynaptic population", "post_population": "postsynaptic population",
                     "receptor": "excitatory or inhibitory", "probability": "connection probability"}
        module.add(DynamicTable(name="projections", description="the description's projections, in order",
                                columns=[VectorData(name=k, description=described[k], data=v)
                                         for k, v in projections.items()]))
        synapses = {"projection": np.concatenate([np.full(len(c), k, np.int32) for k, c in enumerate(lists)]),
                    "pre": np.concatenate([c.pre for c in lists]), "post": np.concatenate([c.post for c in lists]),
                    "weight_na": np.concatenate([c.weight for c in lists]),
                    "delay_ms": np.concatenate([c.delay for c in lists])}
        described = {"projection": "row of the projections table", "pre": "presynaptic cell within its population",
                     "post": "postsynaptic cell within its population", "weight_na": "weight magnitude, nA",
                     "delay_ms": "synaptic delay, ms"}
        n = synapses["pre"].size
        module.add(DynamicTable(name="connections", description="every synapse of the run, drawn from its seed",
                                id=ElementIdentifiers(name="id", data=_gzip(np.arange(n))),
                                columns=[VectorData(name=k, description=described[k], data=_gzip(v))
                                         for k, v in synapses.items()]))
    return nwb


def write_nwb(record: RunRecord, path: str | Path, experimenter: str | list[str] | None = None,
              session_start_time=None) -> Path:
    """Write :func:`to_nwb` (``experimenter``, ``session_start_time``: its fields) to ``path``."""
    pynwb = _need("pynwb")
    path = Path(path)
    with pynwb.NWBHDF5IO(str(path), "w") as io:
        io.write(to_nwb(record, session_start_time=session_start_time, experimenter=experimenter))
    return path


def read_nwb_spikes(path: str | Path) -> SpikeData:
    """The spikes of an NWB file written by :func:`write_nwb`, as :class:`SpikeData` (ms, the run's numbering)."""
    pynwb = _need("pynwb")
    with pynwb.NWBHDF5IO(str(path), "r") as io:
        nwb = io.read()
        units = nwb.units
        pops = list(units["population"][:])
        cells = list(units["cell"][:])
        slices, start = {}, 0
        for p in dict.fromkeys(pops):
            n = pops.count(p)
            slices[p] = (start, start + n)
            start += n
        times, senders = [], []
        for k in range(len(units)):
            st = np.asarray(units.get_unit_spike_times(k), float) * 1e3
            times.append(st)
            senders.append(np.full(st.size, slices[pops[k]][0] + int(cells[k]), np.int32))
        duration_ms = float(json.loads(nwb.notes).get("duration_ms", 0.0)) if nwb.notes else 0.0
        t = np.concatenate(times) if times else np.zeros(0)
        s = np.concatenate(senders) if senders else np.zeros(0, np.int32)
        order = np.lexsort((s, t))
        series = nwb.stimulus["ref_rate"]
        duration_ms = duration_ms or len(series.data) * 1e3 / series.rate
        return SpikeData(t[order], s[order], slices, duration_ms)


def record_of(cfg, result) -> RunRecord:
    """The :class:`RunRecord` of a fresh run of ``cfg`` (a :class:`~scpg.experiments.config.RunConfig`)."""
    import tomli_w

    from scpg.experiments.config import config_to_dict

    return RunRecord(result.spikes, cfg.stimulus, result.connections, tomli_w.dumps(config_to_dict(cfg)), cfg.seed,
                     cfg.backend, cfg.network.name, cfg.network.dt)


def write_format(record: RunRecord, folder: str | Path, name: str, stem: str = "spikes",
                 experimenter: str | list[str] | None = None) -> Path:
    """Write ``record`` as format ``name`` (:data:`SPIKE_FORMATS`) into ``folder`` (``experimenter``: NWB's)."""
    if name not in SPIKE_FORMATS:
        raise ConfigError(f"format = {name!r} is not allowed; allowed: npz, {', '.join(SPIKE_FORMATS)}")
    path = Path(folder) / SPIKE_FORMATS[name].replace("spikes", stem, 1)
    return write_nwb(record, path, experimenter=experimenter) if name == "nwb" else write_neo(record, path)


def experimenters(text: str | None) -> list[str] | None:
    """``--experimenter``: ``"Last, First; Other, Name"`` as NWB's list of people (None: none given)."""
    if text is None:
        return None
    people = [p.strip() for p in text.split(";") if p.strip()]
    if not people:
        raise ConfigError(f"experimenter = {text!r} is empty; allowed: 'Last, First', several separated by ';'")
    return people
