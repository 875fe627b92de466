"""The main job: simulate one configuration and write spikes, summary, figures, config.

Files written into the output folder:

``spikes.npz``       times_ms, senders and the population slices
``summary.json``     the measurements (see :func:`scpg.analysis.summary.summarize`) and provenance
``frequency.csv``    the time-resolved CPG_AB frequency (500 ms sliding window)
``raster.png``       raster, population rates, Ref rate and CPG frequency
``config.toml``      the resolved configuration (rerun it with ``scpg run --config``)
``connections.npz``  the connection lists drawn from the seed (only with ``--connections``: they are the
                     seed's, drawn again from ``config.toml`` where a reader needs them)
"""

from __future__ import annotations

import platform
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Callable

import numpy as np

from scpg import __version__
from scpg.backends.registry import get_backend
from scpg.errors import ConfigError, check_output_folder
from scpg.experiments.config import RunConfig, RunOptions, load_config, save_config
from scpg.model.network import FEEDBACK_PAIR, HALF_CENTRE
from scpg.outputs import check_room, staged
from scpg.records import dumps
from scpg.results import SimulationResult

__all__ = ["ISOLATED_PRESET", "RUN_FILES", "RunOptions", "resolve_run", "run_config", "write_outputs"]

#: ``--isolate-ab`` is ``--preset`` of the CPG_AB-alone counterpart of the chosen preset.
ISOLATED_PRESET = {"paper": "cpg-ab", "cpg-ab": "cpg-ab", "paper-v3": "cpg-ab-v3", "cpg-ab-v3": "cpg-ab-v3",
                   "paper-v2": "cpg-ab-v2", "cpg-ab-v2": "cpg-ab-v2", "paper-v1": "cpg-ab-v1", "cpg-ab-v1": "cpg-ab-v1"}


@contextmanager
def _about(option: str, label: Callable[[str], str]):
    """Errors raised while applying an option name it, as the caller spells options (``label``)."""
    try:
        yield
    except ConfigError as err:
        raise ConfigError(f"{label(option)}: {err}") from None


def resolve_run(options: RunOptions, label: Callable[[str], str] = lambda name: name) -> RunConfig:
    """The :class:`RunConfig` that ``options`` describe; errors name the option by ``label(field)``."""
    from scpg.model.presets import preset
    from scpg.sensors.mapping import SensorMapping
    from scpg.sensors.schedule import constant, parse_stimulus

    o = options
    name = o.preset
    if o.config is not None and (o.preset is not None or o.isolate_ab):
        given = label("preset") if o.preset is not None else label("isolate_ab")
        raise ConfigError(f"{given} and {label('config')} are exclusive; the config file names its network")
    if o.isolate_ab:
        with _about("isolate_ab", label):
            name = name or "paper"
            if name not in ISOLATED_PRESET:
                raise ConfigError(f"preset = {name!r} has no CPG_AB-alone form; allowed: "
                                  f"{', '.join(map(repr, ISOLATED_PRESET))}")
            name = ISOLATED_PRESET[name]
    cfg = load_config(o.config) if o.config is not None else RunConfig(preset(name or "paper"))
    net = cfg.network
    if o.i_st is not None:
        with _about("i_st", label):
            for pop in HALF_CENTRE:
                net.population(pop)
            net = net.with_parameters(HALF_CENTRE, i_offset=o.i_st)
    if o.population_size is not None:
        with _about("population_size", label):
            names = tuple(n for n in HALF_CENTRE + FEEDBACK_PAIR if n in net.population_names)
            net = net.with_population_size(o.population_size, names)
    with _about("sensor_mapping", label):
        mapping = SensorMapping(kind=o.sensor_mapping) if o.sensor_mapping is not None else cfg.stimulus.mapping
    given = next((k for k in ("sensor_voltage", "ref_rate", "stimulus", "sensor_mapping") if getattr(o, k) is not None),
                 None)
    if given is not None and net.sensor_population is None:
        raise ConfigError(f"{label(given)} = {getattr(o, given)!r} has no effect: the network has no sensor population "
                          "(Ref; CPG_AB alone has none); allowed: a network with one, e.g. preset 'paper'")
    stimulus = cfg.stimulus
    if o.sensor_voltage is not None:
        with _about("sensor_voltage", label):
            stimulus = constant(o.sensor_voltage, "V", mapping)
    elif o.ref_rate is not None:
        with _about("ref_rate", label):
            stimulus = constant(o.ref_rate, "Hz", mapping)
    elif o.stimulus is not None:
        stimulus = parse_stimulus(o.stimulus, mapping)
    elif o.sensor_mapping is not None:
        stimulus = replace(stimulus, mapping=mapping)
    changes = {"network": net, "stimulus": stimulus}
    for key in ("duration_ms", "seed", "backend"):
        if getattr(o, key) is not None:
            changes[key] = getattr(o, key)
    return replace(cfg, **changes)


def run_config(cfg: RunConfig) -> SimulationResult:
    """Simulate ``cfg`` on its backend and return the result (the backend checks the run, once)."""
    backend = get_backend(cfg.backend)
    return backend.run(cfg.network, cfg.stimulus, cfg.duration_ms, [cfg.seed])[0]


#: The files a run writes into its folder; those it did not write this time are removed, so that a
#: folder never mixes results of two runs (e.g. an old raster.png beside a new --no-plot summary).
RUN_FILES = ("summary.json", "spikes.npz", "connections.npz", "config.toml", "frequency.csv", "raster.png",
             "spikes.nwb", "spikes.nix", "spikes.neo.pkl")


def write_outputs(cfg: RunConfig, result: SimulationResult, out: str | Path, plot: bool = True,
                  compress_spikes: bool = False, formats: tuple[str, ...] = (),
                  experimenter: list[str] | None = None, connections: bool = False) -> dict:
    """Write every output file of a run into ``out`` and return the summary (``compress_spikes``: zlib;
    ``formats``: also the spikes as NWB and/or Neo, :mod:`scpg.experiments.formats`; ``connections``: also
    ``connections.npz``, which :meth:`~scpg.experiments.formats.RunRecord.from_folder` otherwise draws again
    from ``config.toml``'s network and seed).

    The files are written into a staging folder and replace the earlier run's only when all are
    written (:func:`scpg.outputs.staged`): a full disk or a file-size limit leaves the earlier
    result whole, and says so in one line. The room they need is checked first.
    """
    out = Path(out)
    s = result.spikes
    written = result.connections if connections else None
    conn_bytes = 0 if written is None else sum(c.pre.nbytes + c.post.nbytes + c.weight.nbytes
                                                          + c.delay.nbytes for c in written)
    spike_bytes = s.times_ms.nbytes + s.senders.nbytes
    check_output_folder("--out", out)
    check_room(out, spike_bytes + conn_bytes + 2**20, max(spike_bytes, conn_bytes))
    # Measuring and plotting are imported here, not with the module: a refused option costs no SciPy import.
    from scpg.analysis.summary import population_bursts, summarize, time_resolved_frequency
    from scpg.plotting import plot_run

    bursts = population_bursts(s)  # detected once, used by summary, CSV and figure
    summary = summarize(result, bursts=bursts).to_json()
    summary["provenance"] = {"scpg_version": __version__, "python": platform.python_version(),
                             "stimulus": cfg.stimulus.spec, "network": cfg.network.name,
                             "kernel": result.info.get("kernel")}
    summary["backend_info"] = result.backend_info()
    with staged(out, replaces=RUN_FILES) as tmp:
        (tmp / "summary.json").write_text(dumps(summary, indent=1) + "\n")
        s.save(tmp / "spikes.npz", compressed=compress_spikes)
        if written is not None:
            written.save(tmp / "connections.npz")
        save_config(cfg, tmp / "config.toml")
        f = None
        if result.network.has_half_centre:
            f = time_resolved_frequency(s, bursts=bursts)
            with open(tmp / "frequency.csv", "w") as csv:   # a file, not a name: no compressed-format lookup
                np.savetxt(csv, np.column_stack([f["window_t_ms"], f["window_hz"]]), delimiter=",",
                           header="time_ms,frequency_hz", comments="", fmt="%.6g")
        if plot:
            plot_run(result, tmp / "raster.png", frequency=f)
        if formats:
            from scpg.experiments.formats import RunRecord, write_format

            record = RunRecord(s, cfg.stimulus, result.connections, (tmp / "config.toml").read_text(), cfg.seed,
                               cfg.backend, cfg.network.name, cfg.network.dt)
            for name in formats:
                write_format(record, tmp, name, experimenter=experimenter)
    return summary
