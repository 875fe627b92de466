"""PyNN backend: one translation of the description, run on pyNN.nest, pyNN.neuron or pyNN.spiNNaker.

The translation is the obvious one, because the description already speaks PyNN:

* each LIF population -> ``Population(n, IF_curr_exp(**parameters))``, initialised
  with the run's initial voltages and recording spikes;
* the sensor population -> ``SpikeSourceArray`` replaying the pre-drawn Poisson
  spikes (the same spikes every backend gets), or ``SpikeSourcePoisson`` at the
  stimulus rates (``input_mode="poisson"``; piecewise-constant rates are set per
  segment with ``sim.run`` in between);
* each projection -> ``Projection(pre, post, FromListConnector(list), StaticSynapse(),
  receptor_type=...)`` with our connection list (weights nA, negative for inhibitory
  current synapses as PyNN requires; delays ms);
* spikes come back as a Neo ``Block`` per population; its spike trains are
  flattened into :class:`~scpg.backends.base.SpikeData` for our measurements.

Spike stamps: NEST and sPyNNaker stamp a spike with the end of its step, as we do.
"""

from __future__ import annotations

import glob
import importlib
import importlib.util
import os
import time
import warnings

import numpy as np

from scpg.backends.base import Agreement, Capabilities
from scpg.backends.registry import BackendSpec
from scpg.backends.replay import ReplayBackend
from scpg.errors import check_choice
from scpg.instantiation import RunInputs
from scpg.lowering import cell_numbering
from scpg.model.network import Network, Receptor
from scpg.outputs import stdout_to_stderr
from scpg.records import to_json
from scpg.results import SimulationResult, SpikeData, Timings
from scpg.sensors.schedule import Stimulus

SIMULATORS = ("nest", "neuron", "spiNNaker")
INPUT_MODES = ("replay", "poisson")

#: Our ``IF_curr_exp`` field -> (PyNN's name, unit): the description already speaks PyNN, scale 1.
TRANSLATION = {name: (name, unit) for name, unit in (
    ("v_rest", "mV"), ("v_reset", "mV"), ("v_thresh", "mV"), ("tau_m", "ms"), ("cm", "nF"), ("tau_syn_E", "ms"),
    ("tau_syn_I", "ms"), ("tau_refrac", "ms"), ("i_offset", "nA"))}
#: ``sim.setup`` defaults per simulator. NEST: grid-based ``iaf_psc_exp`` (PyNN's default,
#: ``off_grid``, selects the precise ``iaf_psc_exp_ps``, a different integration scheme).
DEFAULT_SETUP = {"nest": {"spike_precision": "on_grid"}}


NEST = BackendSpec("nest", "scpg.backends.pynn", "PyNNBackend",
                   Capabilities(process_global_state=True, package="nest-simulator", extra="nest",
                                agreement=Agreement(identical=True)), {"simulator": "nest"})
NEURON = BackendSpec("neuron", "scpg.backends.pynn", "PyNNBackend",
                     Capabilities(process_global_state=True, package="neuron", extra="neuron",
                                  agreement=Agreement(False, 0.3, 1.0, 0.15,
                                                      "NEURON integrates V by implicit Euler and finds threshold "
                                                      "crossings between grid points")),
                     {"simulator": "neuron"})
SPINNAKER = BackendSpec("spinnaker", "scpg.backends.pynn", "PyNNBackend",
                        Capabilities(process_global_state=True, supported_dt_ms=(1.0, 0.1), package="sPyNNaker",
                                     extra="spinnaker", returns_spikes=False,
                                     agreement=Agreement(False, 0.0, 1.0, 0.05, "a virtual board returns no spikes; "
                                                         "a real board runs sPyNNaker's fixed-point arithmetic")),
                        {"simulator": "spiNNaker"})


def import_simulator(simulator: str):
    """Import ``pyNN.<simulator>`` quietly (what it prints goes to stderr, not into ``--json``'s stdout);
    ImportError names what is missing. NEURON's mechanisms, where the set-up did not compile them, are
    compiled now, and one line on stderr says so."""
    import sys

    os.environ.setdefault("PYNEST_QUIET", "1")
    if simulator == "neuron":
        # PyNN compiles its NMODL files with nrnivmodl, which it looks up on PATH.
        bindir = os.path.dirname(sys.executable)
        if bindir not in os.environ.get("PATH", "").split(os.pathsep):
            os.environ["PATH"] = bindir + os.pathsep + os.environ.get("PATH", "")
        spec = importlib.util.find_spec("pyNN")
        nmodl = os.path.join(list(spec.submodule_search_locations)[0], "neuron", "nmodl") if spec else None
        if nmodl and os.path.isdir(nmodl) and not glob.glob(os.path.join(nmodl, "*", "libnrnmech.so")):
            print("scpg: compiling PyNN's NEURON mechanisms, once (about 40 s; make run and make test do it at "
                  "set-up)", file=sys.stderr, flush=True)
    with stdout_to_stderr():
        return importlib.import_module(f"pyNN.{simulator}")


def spinnaker_mapping() -> dict:
    """What sPyNNaker did with the network: board kind, cores used, data-specification database."""
    import sqlite3

    from pacman.data import PacmanDataView
    from spinn_front_end_common.data import FecDataView
    from spinn_utilities.config_holder import get_config_bool

    virtual = bool(get_config_bool("Machine", "virtual_board"))
    placements = list(PacmanDataView.iterate_placemements())
    with sqlite3.connect(FecDataView.get_ds_database_path()) as db:  # deleted by sim.end() in production mode
        n_regions, n_bytes = db.execute("SELECT COUNT(*), COALESCE(SUM(size), 0) FROM region").fetchone()
    ring = {}
    for p in placements:          # the ring-buffer statistic and shifts sPyNNaker chose, per LIF population
        app = getattr(p.vertex, "app_vertex", None)
        if app is not None and hasattr(app, "get_ring_buffer_shifts") and app.label not in ring:
            ring[app.label] = {"spikes_per_second": float(app.spikes_per_second),
                               "ring_buffer_sigma": float(app.ring_buffer_sigma),
                               "shifts": [int(x) for x in app.get_ring_buffer_shifts()]}
    return {"virtual_board": virtual, "n_cores": len(placements), "ring_buffers": ring,
            "vertices": sorted({p.vertex.label for p in placements if p.vertex.label}),
            "data_spec_regions": int(n_regions), "data_spec_bytes": int(n_bytes),
            "spikes_valid": not virtual}


class PyNNBackend(ReplayBackend):
    """Run a :class:`~scpg.model.network.Network` through PyNN.

    Parameters
    ----------
    simulator : ``nest`` | ``neuron`` | ``spiNNaker``.
    input_mode : ``replay`` (``SpikeSourceArray`` of the shared draws) | ``poisson`` (``SpikeSourcePoisson``).
    setup_options : extra keyword arguments for ``sim.setup`` (e.g. a SpiNNaker board address is in its config file).
    spikes_per_second, ring_buffer_sigma : sPyNNaker's ring-buffer statistic, given to every LIF population
        (``additional_parameters``); the defaults are those of ``spinnaker-emulated``. Other simulators ignore them.
    """

    def __init__(self, simulator: str = "nest", input_mode: str = "replay", setup_options: dict | None = None,
                 spikes_per_second: float | None = None, ring_buffer_sigma: float | None = None):
        from scpg.backends.spinnaker_emulated import DEFAULT_RING_BUFFER_SIGMA, DEFAULT_SPIKES_PER_SECOND
        from scpg.errors import check_number

        self.spikes_per_second = check_number("spikes_per_second", DEFAULT_SPIKES_PER_SECOND if spikes_per_second
                                              is None else spikes_per_second, low=0.0, low_open=True, high=1e4)
        self.ring_buffer_sigma = check_number("ring_buffer_sigma", DEFAULT_RING_BUFFER_SIGMA if ring_buffer_sigma
                                              is None else ring_buffer_sigma, low=0.0, high=100.0)
        self.simulator = check_choice("simulator", simulator, list(SIMULATORS))
        self.capabilities = {"nest": NEST, "neuron": NEURON, "spiNNaker": SPINNAKER}[self.simulator].capabilities
        self.input_mode = check_choice("input_mode", input_mode, list(INPUT_MODES))
        self.setup_options = {**DEFAULT_SETUP.get(simulator, {}), **(setup_options or {})}
        self.name = simulator.lower()
        try:
            self.sim = import_simulator(self.simulator)
        except Exception as err:  # NEST/NEURON raise more than ImportError when broken
            raise ImportError(f"pyNN.{self.simulator} cannot be imported ({type(err).__name__}: {err})") from None

    def build(self, network: Network, stimulus: Stimulus, inputs: RunInputs) -> dict:
        """Create populations and projections in the current PyNN session; returns the populations."""
        sim = self.sim
        pops = {}
        v_offset = 0
        for pop in network.populations:
            if pop.is_source:
                if self.input_mode == "replay":
                    trains = inputs.source_trains_ms(pop.size, network.dt)
                    if self.simulator == "spiNNaker":  # sPyNNaker takes plain lists of times
                        lists = [t.tolist() for t in trains]
                        if not any(lists):  # sPyNNaker 7.4 fails on all-empty trains: one spike after the end
                            lists[0] = [inputs.n_steps * network.dt + 10 * network.dt]
                        cell = sim.SpikeSourceArray(spike_times=lists)
                    else:
                        from pyNN.parameters import Sequence

                        if self.simulator == "nest":
                            # pyNN.nest emits a SpikeSourceArray spike one min_delay early, and NEST
                            # refuses generator times <= 0: spikes stamped dt (step 0) cannot be sent.
                            # Where every projection from the source is >= 2 steps long, the source fires
                            # one step later through projections one step shorter: the same arrivals,
                            # nothing dropped. Otherwise the first step's spikes are dropped (counted).
                            if self._source_shift_ms(network, inputs):
                                trains = [t + network.dt for t in trains]
                            else:
                                dropped = sum(int(np.sum(t <= network.dt + 1e-9)) for t in trains)
                                trains = [t[t > network.dt + 1e-9] for t in trains]
                                self._dropped = dropped
                        cell = sim.SpikeSourceArray(spike_times=[Sequence(t) for t in trains])
                else:
                    cell = sim.SpikeSourcePoisson(rate=float(stimulus.rate_hz_at(0.0)))
                pops[pop.name] = sim.Population(pop.size, cell, label=pop.name)
                if self.input_mode == "poisson":
                    pops[pop.name].record("spikes")
            else:
                cell = {TRANSLATION[k][0]: v for k, v in to_json(pop.parameters).items()}
                extra = ({"additional_parameters": self.population_parameters()} if self.simulator == "spiNNaker"
                         else {})
                p = sim.Population(pop.size, sim.IF_curr_exp(**cell), label=pop.name, **extra)
                p.initialize(v=inputs.v_init_mv[v_offset:v_offset + pop.size])
                v_offset += pop.size
                p.record("spikes")
                pops[pop.name] = p
        for clist in inputs.connections:
            proj = clist.projection
            if len(clist) == 0:
                continue
            # PyNN's convention for current-based synapses: inhibitory weights are negative
            # (NEST and NEURON add them as signed currents; sPyNNaker takes their magnitude).
            sign = 1.0 if proj.receptor is Receptor.EXCITATORY else -1.0
            delay = clist.delay
            if self.simulator == "nest" and network.population(proj.pre).is_source:
                delay = delay - self._source_shift_ms(network, inputs)   # see the source above
            conn = sim.FromListConnector(np.column_stack([clist.pre, clist.post, sign * clist.weight, delay]),
                                         column_names=["weight", "delay"])
            sim.Projection(pops[proj.pre], pops[proj.post], conn, synapse_type=sim.StaticSynapse(),
                           receptor_type="excitatory" if proj.receptor is Receptor.EXCITATORY else "inhibitory",
                           label=proj.label)
        return pops

    def population_parameters(self) -> dict:
        """sPyNNaker's per-population ring-buffer statistic (its ``additional_parameters``)."""
        return {"spikes_per_second": self.spikes_per_second, "ring_buffer_sigma": self.ring_buffer_sigma}

    def _source_shift_ms(self, network: Network, inputs: RunInputs) -> float:
        """dt when every projection from a source has a delay of at least 2 steps (NEST replay), else 0."""
        if self.simulator != "nest" or self.input_mode != "replay":
            return 0.0
        from_sources = [c.delay for c in inputs.connections
                        if network.population(c.projection.pre).is_source and len(c)]
        ok = from_sources and all(d.min() >= 2 * network.dt - 1e-9 for d in from_sources)
        return network.dt if ok else 0.0

    def run_inputs(self, network: Network, stimulus: Stimulus, inputs: RunInputs) -> SimulationResult:
        """Simulate one run with the given draws; returns spikes in the built-in engine's numbering."""
        sim = self.sim
        t0 = time.perf_counter()
        self._dropped = 0
        delays = [d for c in inputs.connections for d in (c.delay.max(),) if len(c)]
        max_delay = max(delays + [network.dt])
        delay_options = {} if self.simulator == "spiNNaker" else {   # sPyNNaker ignores max_delay
            "min_delay": network.dt, "max_delay": max(max_delay, 2 * network.dt)}
        with stdout_to_stderr():         # what the simulator prints goes to stderr: stdout is --json's
            return self._run(sim, network, stimulus, inputs, t0, delay_options)

    def _run(self, sim, network, stimulus, inputs, t0, delay_options) -> SimulationResult:
        sim.setup(timestep=network.dt, **delay_options, **self.setup_options)
        try:
            pops = self.build(network, stimulus, inputs)
            t_setup = time.perf_counter() - t0
            t1 = time.perf_counter()
            duration = inputs.n_steps * network.dt
            if self.input_mode == "poisson" and any(p.is_source for p in network.populations):
                for start, stop, rate in stimulus.segments(duration):
                    for pop in network.populations:
                        if pop.is_source:
                            pops[pop.name].set(rate=float(rate))
                    sim.run_until(stop)
            else:
                sim.run(duration)
            t_run = time.perf_counter() - t1
            recorded = [p.name for p in network.populations if not p.is_source or self.input_mode == "poisson"]
            blocks = {name: pops[name].get_data("spikes") for name in recorded}
            machine = spinnaker_mapping() if self.simulator == "spiNNaker" else {}
        finally:
            sim.end()
        times, senders = [], []
        slices = cell_numbering(network)  # the lowered numbering: LIF cells first, then sources
        for name, (offset, _) in slices.items():
            pop = network.population(name)
            if pop.name in blocks:
                for train in blocks[pop.name].segments[0].spiketrains:
                    t = np.asarray(train.rescale("ms").magnitude, dtype=float)
                    times.append(t)
                    senders.append(np.full(len(t), offset + int(train.annotations["source_index"])))
            else:  # replayed draws: report what the simulator was given
                src_t = inputs.source_times_ms(network.dt)
                dropping = self.simulator == "nest" and not self._source_shift_ms(network, inputs)
                keep = src_t > network.dt + 1e-9 if dropping else np.ones(len(src_t), bool)
                times.append(src_t[keep])
                senders.append(inputs.source_cells[keep] + offset)
        t_all = np.concatenate(times) if times else np.zeros(0)
        s_all = np.concatenate(senders).astype(np.int32) if senders else np.zeros(0, np.int32)
        if self.simulator != "neuron":  # grid-based simulators: snap float recording noise to the grid
            t_all = np.rint(t_all / network.dt) * network.dt
        order = np.lexsort((s_all, t_all))
        wall = time.perf_counter() - t0
        if self._dropped:
            warnings.warn(f"nest: {self._dropped} source spike(s) of the first step ({network.dt:g} ms) cannot be "
                          "sent through pyNN.nest and were dropped", stacklevel=2)
        spikes = SpikeData(t_all[order], s_all[order], slices, inputs.n_steps * network.dt)
        info = self.backend_info({"simulator": self.simulator, "input_mode": self.input_mode},
                                 {**machine, "dropped_source_spikes": self._dropped})
        return SimulationResult(spikes, network, stimulus, inputs.seed, self.name, network.dt, wall,
                                connections=inputs.connections, info=info, neo_blocks=blocks,
                                timings=Timings(total_s=wall, setup_s=t_setup, run_s=t_run))
