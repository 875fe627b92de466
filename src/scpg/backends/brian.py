"""Brian 2 backend: the same description, connection lists and input spikes, simulated by Brian 2.

Targets: ``numpy`` (runtime, no compiler), ``cython`` (runtime, compiled and
cached in ``~/.cython``), ``cpp_standalone`` (one C++ program per run; its
compile time and the run phase are timed separately).

The model is the PyNN ``IF_curr_exp`` cell written as Brian equations and
integrated with Brian's ``exact`` method, so with the same inputs it follows
the built-in engine step for step. Two conventions are translated here:

* Brian stamps a spike with the start of its step, we with the end:
  recorded times are shifted by +dt.
* Brian counts refractoriness from that start stamp, so ``ceil(tau_refrac/dt)``
  held steps (the built-in engine, sPyNNaker, NEST) are ``(steps + 1) dt`` of
  Brian refractoriness.

The sensor population replays the pre-drawn Poisson spikes of
:func:`scpg.instantiation.prepare_inputs` (``input_mode="replay"``, default) or is
Brian's own ``PoissonGroup`` driven by a ``TimedArray`` of the stimulus
(``input_mode="poisson"``; then its draws differ from the other backends').

:func:`network_objects` builds the Brian 2 objects of one seeded run, by role
(:class:`BrianObjects`), for a user's own ``brian2.Network``; the backend and its
streaming session build through it, so what a user embeds is what ``scpg run
--backend brian2`` simulates.
"""

from __future__ import annotations

import resource
import tempfile
import time
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, replace
from typing import Any, Mapping, Sequence

import numpy as np

from scpg.backends.base import Agreement, Capabilities
from scpg.backends.registry import BackendSpec
from scpg.backends.replay import ReplayBackend
from scpg.errors import ConfigError, check_choice, check_number
from scpg.instantiation import (
    RunInputs,
    RunSeeds,
    bernoulli_probability,
    check_duration,
    chunk_rates_hz,
    draw_source_block,
    prepare_inputs,
    source_probabilities,
    step_rates_hz,
)
from scpg.lowering import LoweredNetwork, lower
from scpg.model.connectivity import Connections
from scpg.model.network import Network, Receptor
from scpg.results import SimulationResult, SpikeData, Timings
from scpg.sensors.schedule import Stimulus, constant, paper_protocol

#: brian2, imported when a backend is built (:func:`import_brian2`), so that the specs below load without it.
b2: Any = None

_BRIAN = Capabilities(package="brian2", extra="brian2", agreement=Agreement(identical=True))
BRIAN2 = BackendSpec("brian2", "scpg.backends.brian", "Brian2Backend", replace(_BRIAN, streams=True),
                     {"target": "numpy"})
BRIAN2_CYTHON = BackendSpec("brian2-cython", "scpg.backends.brian", "Brian2Backend",
                            replace(_BRIAN, streams=True), {"target": "cython"})
BRIAN2_STANDALONE = BackendSpec("brian2-standalone", "scpg.backends.brian", "Brian2Backend",
                                replace(_BRIAN, process_global_state=True), {"target": "cpp_standalone"})


def import_brian2():
    """Import brian2 once (a one-line ImportError, which the registry turns into 'install scpg[brian2]')."""
    global b2
    if b2 is None:
        try:
            import brian2
        except ImportError as err:
            raise ImportError(f"brian2 is not installed ({err})") from None
        b2 = brian2
    return b2


TARGETS = ("numpy", "cython", "cpp_standalone")
INPUT_MODES = ("replay", "poisson")

#: Our ``IF_curr_exp`` field -> (Brian 2 variable, unit it is given in). ``tau_refrac`` becomes the
#: ``t_refrac`` of the ``refractory`` keyword, (ceil(tau_refrac / dt) + 1) dt (module docstring).
TRANSLATION = {"v_rest": ("v_rest", "mV"), "v_reset": ("v_reset", "mV"), "v_thresh": ("v_thresh", "mV"),
               "tau_m": ("tau_m", "ms"), "cm": ("c_m", "nF"), "tau_syn_E": ("tau_syn_E", "ms"),
               "tau_syn_I": ("tau_syn_I", "ms"), "i_offset": ("i_offset", "nA"), "tau_refrac": ("t_refrac", "ms")}


#: The environment variable that sets the optimisation level of the C++ Brian compiles (its Cython extensions and
#: the standalone program): ``0``, ``1``, ``2``, ``3``, ``s`` or ``g``, in place of the ``-O3`` of Brian's
#: ``prefs.codegen.cpp.extra_compile_args_gcc``. Unset: Brian's own flags. A cold build of the paper network's 18
#: Cython extensions takes about half as long at ``0`` as at Brian's ``-O3``, with the same spikes
#: (docs/backends.md); the test suite builds at ``0``. Brian's Cython cache does not key on the flags, so a level
#: has a cache folder of its own beside Brian's (``brian_extensions-O0``): no run at Brian's flags loads them.
OPTIMISATION_VARIABLE = "SCPG_BRIAN2_OPT"
OPTIMISATION_LEVELS = ("0", "1", "2", "3", "s", "g")


def compile_args(args: Sequence[str], environ: Mapping[str, str] | None = None) -> list[str]:
    """Brian's C++ compiler arguments ``args`` with the optimisation level :data:`OPTIMISATION_VARIABLE` asks for
    (every ``-O`` flag replaced by one; the other flags kept), or ``args`` unchanged where it is unset or empty."""
    import os

    level = (os.environ if environ is None else environ).get(OPTIMISATION_VARIABLE, "").strip()
    if not level:
        return list(args)
    check_choice(OPTIMISATION_VARIABLE, level, list(OPTIMISATION_LEVELS))
    return [a for a in args if not a.startswith("-O")] + [f"-O{level}"]


@contextmanager
def brian_settings(target: str | None = None, standalone_dir: str | None = None):
    """Set Brian 2's code-generation target (or the standalone device) and its C++ optimisation level
    (:func:`compile_args`) for a block, then restore them."""
    import_brian2()
    old_target = b2.prefs.codegen.target
    old_args = list(b2.prefs.codegen.cpp.extra_compile_args_gcc)
    old_cache = b2.prefs.codegen.runtime.cython.cache_dir
    args = compile_args(old_args)
    if args != old_args:
        from brian2.codegen.runtime.cython_rt.extension_manager import get_cython_cache_dir

        b2.prefs.codegen.cpp.extra_compile_args_gcc = args
        b2.prefs.codegen.runtime.cython.cache_dir = f"{get_cython_cache_dir()}{args[-1]}"
    try:
        if standalone_dir is not None:
            b2.set_device("cpp_standalone", directory=standalone_dir, build_on_run=False)
            b2.device.reinit()
            b2.device.activate(directory=standalone_dir, build_on_run=False)
        elif target is not None:
            b2.prefs.codegen.target = target
        yield
    finally:
        if standalone_dir is not None:
            b2.device.reinit()
            b2.set_device("runtime")
        b2.prefs.codegen.target = old_target
        b2.prefs.codegen.cpp.extra_compile_args_gcc = old_args
        b2.prefs.codegen.runtime.cython.cache_dir = old_cache


@contextmanager
def earlier_objects_frozen():
    """A block whose full garbage collections skip the objects alive when it starts (``gc.freeze``, undone after).

    ``Network.run`` starts with ``gc.collect()`` (for Brian's warnings on objects never run), which traverses every
    object of the process: with Brian and sympy loaded, about half of a short session chunk's time. Objects made
    in the block are still collected; the earlier ones wait for the next collection outside it. Where the
    caller has frozen objects already, its permanent generation is left exactly as it is."""
    import gc

    if gc.get_freeze_count():
        yield
        return
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()

EQUATIONS = """
dv/dt = (v_rest - v) / tau_m + (I_e - I_i + i_offset) / c_m : volt (unless refractory)
dI_e/dt = -I_e / tau_syn_E : amp
dI_i/dt = -I_i / tau_syn_I : amp
v_rest : volt (constant)
v_reset : volt (constant)
v_thresh : volt (constant)
tau_m : second (constant)
c_m : farad (constant)
tau_syn_E : second (constant)
tau_syn_I : second (constant)
i_offset : amp (constant)
t_refrac : second (constant)
"""


#: ``network_objects``' defaults: those of ``scpg run`` (the paper's step protocol, 5 s).
DEFAULT_STIMULUS = "paper-steps"
DEFAULT_DURATION_MS = 5000.0


@dataclass(frozen=True, eq=False)
class BrianObjects:
    """The Brian 2 objects of one seeded sCPG run, by role (:func:`network_objects` builds them).

    Add :meth:`objects` to a ``brian2.Network`` (beside any objects of your own), run it for
    ``duration_ms`` and read the sCPG's spikes with :meth:`spikes`.

    Attributes
    ----------
    network : the description.
    draws : the seeded draws simulated: connections, initial V (mV), source spikes (steps).
    lowered : the lowered network: ``lowered.slices`` is the cell numbering of :meth:`spikes`.
    cells : ``NeuronGroup`` of every LIF cell, in the lowered numbering (``v`` in volt,
        ``I_e``/``I_i`` in amp; parameters as in :data:`TRANSLATION`).
    sources : the sensor population's group: ``SpikeGeneratorGroup`` replaying ``draws``
        (``input_mode="replay"``) or ``PoissonGroup`` (``"poisson"``); ``None`` without sources.
    groups : LIF population name -> its cells (``cells`` itself, or a ``Subgroup`` of it).
    inputs : source population name -> its cells (``sources`` itself, or a ``Subgroup`` of it; of a
        ``SpikeGeneratorGroup`` holding several populations, ``(sources, start, stop)``: it cannot be sliced).
    synapses : ``"cells_excitatory"``, ``"cells_inhibitory"`` (from LIF cells), ``"sources_excitatory"``,
        ``"sources_inhibitory"`` (from the sources) -> ``Synapses`` (``w`` in amp, ``delay`` in second);
        only those that hold synapses. :meth:`projection` finds one projection's synapses in them.
    monitors : ``"cells"`` (every LIF cell) and, in ``"poisson"`` mode, ``"sources"`` -> ``SpikeMonitor``.
    input_mode : ``"replay"`` or ``"poisson"``.
    """

    network: Network
    draws: RunInputs
    lowered: LoweredNetwork
    cells: Any
    sources: Any
    groups: Mapping[str, Any]
    inputs: Mapping[str, Any]
    synapses: Mapping[str, Any]
    monitors: Mapping[str, Any]
    input_mode: str
    _projections: Mapping[str, np.ndarray]   # per synapses key: the projection index of each synapse

    @property
    def duration_ms(self) -> float:
        """The time (ms) the draws (and a ``"poisson"`` stimulus) cover: run the network this long."""
        return self.draws.n_steps * self.network.dt

    def objects(self) -> tuple:
        """Every Brian object to add to a ``brian2.Network``: ``Network(*objs.objects(), *yours)``."""
        return (self.cells, *([self.sources] if self.sources is not None else ()), *self.synapses.values(),
                *self.monitors.values())

    def projection(self, label: str, receptor: Receptor | str | None = None) -> tuple[Any, np.ndarray]:
        """``(synapses, indices)``: the ``Synapses`` holding projection ``label`` (``"A->B"``) and the
        indices of its synapses in it (e.g. ``syn.w[indices] *= 2``; ``(None, [])`` where none was drawn);
        ``receptor`` (``excitatory`` | ``inhibitory``) picks one of two projections with the same label."""
        if receptor is not None:
            receptor = Receptor(check_choice("receptor", getattr(receptor, "value", receptor),
                                             [r.value for r in Receptor]))
        found = [p for p in self.network.projections
                 if p.label == label and (receptor is None or p.receptor is receptor)]
        if len({p.receptor for p in found}) != 1:
            allowed = sorted({f"{p.label} ({p.receptor.value})" for p in self.network.projections})
            what = "is ambiguous: give receptor" if found else "is not in the network"
            raise ConfigError(f"projection = {label!r} {what}; allowed: {', '.join(allowed)}")
        side = "sources" if self.network.population(found[0].pre).is_source else "cells"
        key = f"{side}_{found[0].receptor.value}"
        if key not in self.synapses:      # every synapse of it was dropped (p = 0 or zero weight)
            return None, np.zeros(0, np.int64)
        ks = [self.network.projections.index(p) for p in found]
        projection = self._projections[key]
        return self.synapses[key], np.flatnonzero(np.isin(projection, ks))

    def spikes(self, duration_ms: float | None = None) -> SpikeData:
        """The sCPG's spikes as :class:`~scpg.results.SpikeData`, as the backend returns them: stamped at the
        end of their step (ms), senders numbered as ``lowered.slices`` (LIF cells, then sources), up to
        ``duration_ms`` (default: the time ``cells`` have been simulated)."""
        dt = self.network.dt
        if duration_ms is None:
            n_steps = int(round(float(self.cells.t / b2.ms) / dt))
        else:
            n_steps = check_duration(duration_ms, dt)
        events = [_monitored(self.monitors["cells"], dt)]
        if "sources" in self.monitors:
            s_steps, s_cells = _monitored(self.monitors["sources"], dt)
        else:
            s_steps, s_cells = self.draws.source_steps, self.draws.source_cells
        events.append((s_steps, s_cells + self.lowered.n_cells))
        steps = np.concatenate([e[0] for e in events])
        cells = np.concatenate([e[1] for e in events])
        keep = steps < n_steps
        steps, cells = steps[keep], cells[keep]
        order = np.lexsort((cells, steps))
        return SpikeData((steps[order] + 1) * dt, cells[order].astype(np.int32), dict(self.lowered.slices),
                         n_steps * dt)


def _monitored(monitor, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(step, cell)`` of a ``SpikeMonitor``'s spikes (Brian stamps the start of the step)."""
    return (np.rint(np.asarray(monitor.t / b2.ms) / dt).astype(np.int64), np.asarray(monitor.i, dtype=np.int64))


def network_objects(network: Network, seed: int, stimulus: Stimulus | None = None, duration_ms: float | None = None,
                    *, input_mode: str = "replay", connections: Connections | None = None,
                    draws: RunInputs | None = None, name: str = "scpg") -> BrianObjects:
    """The Brian 2 objects of ``network`` for run seed ``seed``, to add to your own ``brian2.Network``.

    Run under Brian's current device and code-generation target; run them for ``duration_ms``
    and they fire exactly as ``scpg run --backend brian2`` does with the same network, stimulus,
    duration and seed.

    Parameters
    ----------
    network : the description (``dt`` in ms becomes the objects' ``dt``).
    seed : run seed: connections, initial V and the sensor's Poisson spikes (:class:`~scpg.instantiation.RunSeeds`).
    stimulus : the sensor population's rate schedule (V or Hz); default ``paper-steps``, as ``scpg run``:
        0 V, 5 V during 1-2 s and 3-4 s.
    duration_ms : time (ms) the source spikes are drawn for; default 5000 (``scpg run``), or that of ``draws``.
    input_mode : ``replay`` (a ``SpikeGeneratorGroup`` of scpg's seeded draws) | ``poisson`` (Brian's
        ``PoissonGroup`` at the stimulus rate, drawn by Brian's own generator: other spikes).
    connections : synapses to use instead of those drawn from ``seed``.
    draws : the draws of ``seed``, already made (:func:`~scpg.instantiation.prepare_inputs`), used as they are.
    name : prefix of the Brian objects' names (``{name}_lif``, ...); two sCPGs in one Network need two.

    Returns
    -------
    BrianObjects
    """
    import gc

    import_brian2()
    # Brian names each code object after its owner, with a suffix while an object of that name lives, and the name
    # is in the generated code. An earlier run's objects linger in reference cycles until the collector runs: the
    # next build's suffixed names were new code to Cython, 5 extensions compiled again (15-30 s) on every second run
    # of a process. Collected first, each build reuses the cached extensions (tested).
    gc.collect()
    input_mode = check_choice("input_mode", input_mode, list(INPUT_MODES))
    stimulus = paper_protocol(DEFAULT_STIMULUS) if stimulus is None else stimulus
    stimulus.check_resolution(network.dt)
    if draws is None:
        draws = prepare_inputs(network, stimulus, DEFAULT_DURATION_MS if duration_ms is None else duration_ms,
                               seed, connections)
    elif draws.seed != seed or connections is not None or (
            duration_ms is not None and check_duration(duration_ms, network.dt) != draws.n_steps):
        raise ConfigError(f"draws (seed {draws.seed}, {draws.n_steps * network.dt:g} ms) disagree with seed = "
                          f"{seed!r}, duration_ms = {duration_ms!r} or connections; allowed: draws alone, made "
                          "for this seed and duration")
    dt = network.dt * b2.ms
    batch = lower(network, [draws.connections])
    n_cells, n_src = batch.n_cells, batch.n_sources
    cells = b2.NeuronGroup(n_cells, EQUATIONS, threshold="v >= v_thresh", reset="v = v_reset",
                           refractory="t_refrac", method="exact", dt=dt, name=f"{name}_lif")
    for ours, (brian_name, unit) in TRANSLATION.items():
        if ours != "tau_refrac":  # "cm" is a Brian unit name, hence "c_m"
            setattr(cells, brian_name, batch.parameter(ours) * getattr(b2, unit))
    held = batch.refrac_steps.astype(float)
    cells.t_refrac = (held + 1.0) * network.dt * b2.ms  # see module docstring
    cells.v = draws.v_init_mv * b2.mV
    monitors, sources = {}, None
    if n_src:
        if input_mode == "replay":
            sources = b2.SpikeGeneratorGroup(n_src, draws.source_cells, draws.source_steps * network.dt * b2.ms,
                                             dt=dt, name=f"{name}_sources")
        else:
            rates = b2.TimedArray(step_rates_hz(stimulus, network, draws.n_steps) * b2.Hz, dt=dt)
            sources = b2.PoissonGroup(n_src, rates="sensor_rate(t)", dt=dt, name=f"{name}_sources",
                                      namespace={"sensor_rate": rates})
            monitors["sources"] = b2.SpikeMonitor(sources, name=f"{name}_source_spikes")
    synapses, projections = {}, {}
    pre, post, w, d = batch.synapses(0)
    proj = batch.projection
    for receptor, sel in ((Receptor.EXCITATORY, w > 0), (Receptor.INHIBITORY, w < 0)):
        current = "I_e" if receptor is Receptor.EXCITATORY else "I_i"
        for side, group, lo, hi in (("cells", cells, 0, n_cells), ("sources", sources, n_cells, batch.n_pre)):
            mask = sel & (pre >= lo) & (pre < hi)
            if group is None or not mask.any():
                continue
            syn = b2.Synapses(group, cells, "w : amp (constant)", on_pre=f"{current}_post += w", dt=dt,
                              name=f"{name}_syn_{current}_{'lif' if lo == 0 else 'src'}")
            syn.connect(i=pre[mask] - lo, j=post[mask])
            syn.w = np.abs(w[mask]) * b2.nA
            syn.delay = d[mask] * network.dt * b2.ms
            synapses[f"{side}_{receptor.value}"] = syn
            projections[f"{side}_{receptor.value}"] = proj[mask]
    monitors = {"cells": b2.SpikeMonitor(cells, name=f"{name}_lif_spikes"), **monitors}
    groups = {p: _view(cells, a, b) for p, (a, b) in batch.slices.items() if not network.population(p).is_source}
    # a SpikeGeneratorGroup has no subgroups: with several source populations each is its (start, stop) in it
    inputs = {p: (_view(sources, a - n_cells, b - n_cells) if hasattr(sources, "__getitem__") or
                  (a - n_cells, b - n_cells) == (0, n_src) else (sources, a - n_cells, b - n_cells))
              for p, (a, b) in batch.slices.items() if network.population(p).is_source}
    return BrianObjects(network, draws, batch, cells, sources, groups, inputs, synapses, monitors, input_mode,
                        projections)


def _view(group, start: int, stop: int):
    """``group`` where cells ``[start, stop)`` fill it, else its ``Subgroup``."""
    return group if (start, stop) == (0, len(group)) else group[start:stop]


class Brian2Backend(ReplayBackend):
    """Run a :class:`~scpg.model.network.Network` on Brian 2.

    Parameters
    ----------
    target : ``numpy`` | ``cython`` | ``cpp_standalone``.
    input_mode : ``replay`` (the shared pre-drawn spikes) | ``poisson`` (Brian's PoissonGroup).
    build_dir : folder for ``cpp_standalone`` builds, kept (default: a temporary folder per run, removed after it).
    """

    name = "brian2"

    def __init__(self, target: str = "numpy", input_mode: str = "replay", build_dir: str | None = None):
        import_brian2()
        self.target = check_choice("brian2 target", target, list(TARGETS))
        self.capabilities = {"numpy": BRIAN2, "cython": BRIAN2_CYTHON,
                             "cpp_standalone": BRIAN2_STANDALONE}[self.target].capabilities
        self.input_mode = check_choice("input_mode", input_mode, list(INPUT_MODES))
        self.build_dir = build_dir

    def open(self, network: Network, seeds: Sequence[int],
             connections: Sequence[Connections] | None = None) -> "Brian2Session":
        """A streaming session (one network), the counterpart of the native engine's ``open``."""
        return Brian2Session(self, network, seeds, connections)

    def run_inputs(self, network: Network, stimulus: Stimulus, inputs: RunInputs) -> SimulationResult:
        """Simulate one run with the given draws."""
        t0 = time.perf_counter()
        standalone = self.target == "cpp_standalone"
        # A build folder of our own is removed once the spikes are read (7 MB of C++ objects a run).
        folder = (nullcontext(self.build_dir) if self.build_dir or not standalone
                  else tempfile.TemporaryDirectory(prefix="scpg_brian_"))
        with folder as directory, brian_settings(None if standalone else self.target, directory):
            objs = network_objects(network, inputs.seed, stimulus, input_mode=self.input_mode, draws=inputs)
            net = b2.Network(*objs.objects())
            t_setup = time.perf_counter() - t0
            t1, cpu1 = time.perf_counter(), time.process_time()
            net.run(inputs.n_steps * network.dt * b2.ms, namespace={})
            compile_s = run_binary_s = None
            if standalone:
                # compiled first, then run alone: the program's CPU time is then its child process's
                b2.device.build(directory=directory, compile=True, run=False, debug=False)
                compile_s = sum(v for v in b2.device.timers["compile"].values() if v is not None)
                before = resource.getrusage(resource.RUSAGE_CHILDREN)
                t2 = time.perf_counter()
                b2.device.run(directory=directory)
                run_s = time.perf_counter() - t2
                after = resource.getrusage(resource.RUSAGE_CHILDREN)
                run_cpu_s = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
                run_binary_s = b2.device.timers["run_binary"]
            else:
                run_s, run_cpu_s = time.perf_counter() - t1, time.process_time() - cpu1
            spikes = objs.spikes(inputs.n_steps * network.dt)
        wall = time.perf_counter() - t0
        timings = Timings(total_s=wall, setup_s=t_setup, run_s=run_s, compile_s=compile_s, run_binary_s=run_binary_s,
                          run_cpu_s=run_cpu_s)
        return SimulationResult(spikes, network, stimulus, inputs.seed, self.name, network.dt, wall,
                                connections=inputs.connections, timings=timings,
                                info=self.backend_info({"target": self.target, "input_mode": self.input_mode}))


class Brian2Session:
    """One network on Brian 2 (runtime targets), advanced in chunks with the current sensor value.

    The interface of :class:`~scpg.backends.native.engine.NativeSession`: ``advance(n_steps,
    rate_hz)`` returns uint8 spikes (1, n_steps, cells + sources). The sensor
    spikes of each chunk are drawn exactly as the native engine draws them (same seed
    stream, same Bernoulli rule) and handed to a ``SpikeGeneratorGroup``, so with the same
    rates the two sessions produce the same spikes, chunk after chunk. Every ``advance``
    is one ``Network.run`` call, whose fixed cost dominates short chunks.
    """

    def __init__(self, backend: "Brian2Backend", network: Network, seeds: Sequence[int],
                 connections: Sequence[Connections] | None = None):
        if len(seeds) != 1:
            raise ConfigError(f"a Brian 2 session runs one network; got {len(seeds)} seeds; allowed: exactly one")
        if backend.target == "cpp_standalone":
            raise ConfigError("brian2 target = 'cpp_standalone' cannot stream; allowed: 'numpy' or 'cython'")
        self.target = backend.target
        self.network = network
        self.seeds = [RunSeeds.from_seed(seeds[0])]
        inputs = prepare_inputs(network, constant(0.0), network.dt, seeds[0],
                                None if connections is None else connections[0])
        self.connections = [inputs.connections]
        with brian_settings(self.target):
            objs = network_objects(network, seeds[0], constant(0.0), draws=inputs)
            self._net = b2.Network(*objs.objects())
        self.batch, self._monitor, self._sources = objs.lowered, objs.monitors["cells"], objs.sources
        self._rng = np.random.default_rng(self.seeds[0].input_spikes)
        self._read = 0
        self.step = 0

    @property
    def dt(self) -> float:
        return self.network.dt

    @property
    def t_ms(self) -> float:
        return self.step * self.network.dt

    @property
    def n_networks(self) -> int:
        return 1

    @property
    def slices(self) -> dict[str, tuple[int, int]]:
        return self.batch.slices

    def warm_up(self) -> None:
        """Nothing to load ahead: Brian 2 generates each chunk's code at run time (cached after the first)."""

    def advance(self, n_steps: int, rate_hz=None, source_rates_hz=None) -> np.ndarray:
        """As :meth:`scpg.backends.native.engine.NativeSession.advance` (the same draws, so the same sources)."""
        dt = self.network.dt
        n_cells, n_src = self.batch.n_cells, self.batch.n_sources
        if source_rates_hz is None:
            r = chunk_rates_hz(1, n_steps, rate_hz)[0]
            n_steps = r.shape[0]
        else:
            n_steps = int(check_number("n_steps", n_steps, low=1, high=10**8, integer=True))
        out = np.zeros((1, n_steps, n_cells + n_src), dtype=np.uint8)
        if n_src:
            if source_rates_hz is None:
                src = draw_source_block(self._rng, bernoulli_probability(r, dt), n_src)
            else:
                src = self._rng.random((n_steps, n_src)) < source_probabilities(1, n_src, source_rates_hz, dt)[0]
            k, cell = np.nonzero(src)
            self._sources.set_spikes(cell, (self.step + k) * dt * b2.ms)
            out[0, :, n_cells:] = src
        with brian_settings(self.target), earlier_objects_frozen():
            self._net.run(n_steps * dt * b2.ms, namespace={})
        t = np.asarray(self._monitor.t[self._read:] / b2.ms)
        i = np.asarray(self._monitor.i[self._read:])
        self._read += len(t)
        out[0, np.rint(t / dt).astype(np.int64) - self.step, i] = 1
        self.step += n_steps
        return out
