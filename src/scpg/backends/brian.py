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
"""

from __future__ import annotations

import tempfile
import time
from contextlib import contextmanager, nullcontext
from dataclasses import replace
from typing import Sequence

import numpy as np

from scpg.backends.base import Agreement, Capabilities
from scpg.backends.registry import BackendSpec
from scpg.backends.replay import ReplayBackend
from scpg.errors import ConfigError, check_choice
from scpg.instantiation import (
    RunInputs,
    RunSeeds,
    bernoulli_probability,
    chunk_rates_hz,
    draw_source_block,
    prepare_inputs,
    step_rates_hz,
)
from scpg.lowering import lower
from scpg.model.connectivity import Connections
from scpg.model.network import Network
from scpg.results import SimulationResult, SpikeData, Timings
from scpg.sensors.schedule import Stimulus, constant

#: brian2, imported when a backend is built (:func:`import_brian2`), so that the specs below load without it.
b2 = None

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


@contextmanager
def brian_settings(target: str | None = None, standalone_dir: str | None = None):
    """Set Brian 2's code-generation target (or the standalone device) for a block, then restore both."""
    import_brian2()
    old_target = b2.prefs.codegen.target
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
            net, lif_mon, src_monitor, low = self._build(network, stimulus, inputs)
            t_setup = time.perf_counter() - t0
            t1 = time.perf_counter()
            net.run(inputs.n_steps * network.dt * b2.ms, namespace={})
            compile_s = run_binary_s = None
            if standalone:
                b2.device.build(directory=directory, compile=True, run=True, debug=False)
                compile_s = sum(v for v in b2.device.timers["compile"].values() if v is not None)
                run_binary_s = b2.device.timers["run_binary"]
                run_s = float(b2.device._last_run_time)
            else:
                run_s = time.perf_counter() - t1
            steps = np.rint(np.asarray(lif_mon.t / b2.ms) / network.dt).astype(np.int64)
            cells = np.asarray(lif_mon.i, dtype=np.int64)
            if src_monitor is not None:
                s_steps = np.rint(np.asarray(src_monitor.t / b2.ms) / network.dt).astype(np.int64)
                s_cells = np.asarray(src_monitor.i, dtype=np.int64)
            else:
                s_steps, s_cells = inputs.source_steps, inputs.source_cells
        wall = time.perf_counter() - t0
        n_cells = low.n_cells
        all_steps = np.concatenate([steps, s_steps])
        all_cells = np.concatenate([cells, s_cells + n_cells])
        order = np.lexsort((all_cells, all_steps))
        spikes = SpikeData((all_steps[order] + 1) * network.dt, all_cells[order].astype(np.int32),
                           dict(low.slices), inputs.n_steps * network.dt)
        timings = Timings(total_s=wall, setup_s=t_setup, run_s=run_s, compile_s=compile_s, run_binary_s=run_binary_s)
        return SimulationResult(spikes, network, stimulus, inputs.seed, self.name, network.dt, wall,
                                connections=inputs.connections, timings=timings,
                                info=self.backend_info({"target": self.target, "input_mode": self.input_mode}))

    def _build(self, network: Network, stimulus: Stimulus, inputs: RunInputs):
        dt = network.dt * b2.ms
        batch = lower(network, [inputs.connections])
        n_cells, n_src = batch.n_cells, batch.n_sources
        cells = b2.NeuronGroup(n_cells, EQUATIONS, threshold="v >= v_thresh", reset="v = v_reset",
                               refractory="t_refrac", method="exact", dt=dt, name="lif")
        for ours, (name, unit) in TRANSLATION.items():
            if ours != "tau_refrac":  # "cm" is a Brian unit name, hence "c_m"
                setattr(cells, name, batch.parameter(ours) * getattr(b2, unit))
        held = batch.refrac_steps.astype(float)
        cells.t_refrac = (held + 1.0) * network.dt * b2.ms  # see module docstring
        cells.v = inputs.v_init_mv * b2.mV
        objects = [cells]
        src_monitor = None
        if n_src:
            if self.input_mode == "replay":
                sources = b2.SpikeGeneratorGroup(n_src, inputs.source_cells, inputs.source_steps * network.dt * b2.ms,
                                                 dt=dt, name="sources")
            else:
                rates = b2.TimedArray(step_rates_hz(stimulus, network, inputs.n_steps) * b2.Hz, dt=dt)
                sources = b2.PoissonGroup(n_src, rates="sensor_rate(t)", dt=dt, name="sources",
                                          namespace={"sensor_rate": rates})
                src_monitor = b2.SpikeMonitor(sources, name="source_spikes")
                objects.append(src_monitor)
            objects.append(sources)
        n_pre = batch.n_pre
        pre, post, w, d = batch.synapses(0)
        for receptor, sel in (("I_e", w > 0), ("I_i", w < 0)):
            for group, lo, hi in ((cells, 0, n_cells), (sources if n_src else None, n_cells, n_pre)):
                mask = sel & (pre >= lo) & (pre < hi)
                if group is None or not mask.any():
                    continue
                syn = b2.Synapses(group, cells, "w : amp (constant)", on_pre=f"{receptor}_post += w", dt=dt,
                                  name=f"syn_{receptor}_{'lif' if lo == 0 else 'src'}")
                syn.connect(i=pre[mask] - lo, j=post[mask])
                syn.w = np.abs(w[mask]) * b2.nA
                syn.delay = d[mask] * network.dt * b2.ms
                objects.append(syn)
        monitor = b2.SpikeMonitor(cells, name="lif_spikes")
        objects.append(monitor)
        return b2.Network(*objects), monitor, src_monitor, batch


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
            self._net, self._monitor, _, self.batch = backend._build(network, constant(0.0), inputs)
        self._sources = self._net["sources"] if self.batch.n_sources else None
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

    def advance(self, n_steps: int, rate_hz=None) -> np.ndarray:
        r = chunk_rates_hz(1, n_steps, rate_hz)[0]
        n_steps = r.shape[0]
        dt = self.network.dt
        n_cells, n_src = self.batch.n_cells, self.batch.n_sources
        out = np.zeros((1, n_steps, n_cells + n_src), dtype=np.uint8)
        if n_src:
            src = draw_source_block(self._rng, bernoulli_probability(r, dt), n_src)
            k, cell = np.nonzero(src)
            self._sources.set_spikes(cell, (self.step + k) * dt * b2.ms)
            out[0, :, n_cells:] = src
        with brian_settings(self.target):
            self._net.run(n_steps * dt * b2.ms, namespace={})
        t = np.asarray(self._monitor.t[self._read:] / b2.ms)
        i = np.asarray(self._monitor.i[self._read:])
        self._read += len(t)
        out[0, np.rint(t / dt).astype(np.int64) - self.step, i] = 1
        self.step += n_steps
        return out
