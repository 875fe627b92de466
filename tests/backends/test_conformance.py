"""Every registered backend against the same contract (one module, parametrised over the registry).

Each backend declares in its :class:`~scpg.backends.base.Capabilities` how closely it follows
the built-in engine (``agreement``), which time steps it runs and whether it streams; these
tests hold it to what it declares. A backend whose simulator is not installed is skipped with
the extra to install; the cases a backend cannot take part in are listed in UNSUPPORTED with
the reason.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scpg.backends.base import Backend, Capabilities, Session
from scpg.backends.isolated import backend_for
from scpg.backends.registry import BUILTIN, available_backends, backend_spec, capabilities, get_backend
from scpg.errors import ConfigError
from scpg.experiments.compare import AGREEMENT_STIMULUS, spike_agreement
from scpg.instantiation import prepare_inputs
from scpg.model import LIFParameters, Network, Population, paper_network
from scpg.model.network import CellType, InitialVoltage
from scpg.sensors import paper_protocol

NET = paper_network()
BACKENDS = available_backends()

#: (backend, case) -> why the backend cannot take part in the case.
UNSUPPORTED = {
    ("spinnaker", "analytic"): "a virtual board builds and maps the network but returns no spikes",
    ("spinnaker", "agreement"): "a virtual board builds and maps the network but returns no spikes",
    ("spinnaker", "given_connections"): "a virtual board builds and maps the network but returns no spikes",
}


#: Backends whose model code is another's, in the cases that would only build one more network for them: Brian 2's
#: Cython target and its standalone device run the numpy target's equations, resets and synapses (``brian2``, which
#: takes every case), compiled. They take the cases on the paper's own draws (agreement, session), which prove the
#: compiled network identical to the engine's; each further network would be a cold build of 15-40 s (the suite's
#: time, docs/development.md).
SAME_MODEL_CODE = {"brian2-cython": "brian2", "brian2-standalone": "brian2"}


def on_new_networks(names) -> list[str]:
    """``names`` less the backends whose cases on a network other than the paper's are their twin's."""
    return [n for n in names if n not in SAME_MODEL_CODE or SAME_MODEL_CODE[n] not in names]


def backend(name: str, case: str):
    """The backend (in its own process where it declares process-global state), or a skip with the reason."""
    if (name, case) in UNSUPPORTED:
        pytest.skip(f"{name} does not support {case}: {UNSUPPORTED[name, case]}")
    try:
        return backend_for(name)
    except ConfigError as err:  # not installed: the message names the extra
        pytest.skip(str(err))


def single_cell(i_offset: float, tau_refrac: float, dt: float = 1.0) -> Network:
    cell = Population("X", 1, CellType.IF_CURR_EXP, LIFParameters(i_offset=i_offset, tau_refrac=tau_refrac))
    return Network((cell,), (), dt=dt, initial_voltage=InitialVoltage.REST, sensor_population=None, name="cell")


def test_every_builtin_backend_is_registered_by_its_entry_point():
    from importlib.metadata import entry_points

    points = {ep.name: ep.value for ep in entry_points(group="scpg.backends")}
    assert points == BUILTIN and set(BACKENDS) >= set(points)


@pytest.mark.parametrize("name", sorted(BUILTIN))
def test_each_spec_is_declared_beside_its_engine_and_loads_without_its_simulator(name):
    """The spec lives in the engine's own module, which imports no simulator until a backend is built."""
    import subprocess
    import sys

    module, attr = BUILTIN[name].split(":")
    spec = backend_spec(name)
    assert spec.module.split(".")[:3] == module.split(".")[:3]
    code = (f"import sys, importlib; m = importlib.import_module({module!r}); getattr(m, {attr!r}); "
            "print(sorted(k for k in ('brian2', 'pyNN', 'nest', 'neuron', 'spynnaker') if k in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@pytest.mark.parametrize("name", BACKENDS)
def test_capabilities_are_declared_and_consistent(name):
    caps = capabilities(name)
    assert isinstance(caps, Capabilities)
    if caps.agreement.identical:
        assert caps.agreement.shared_fraction == 1.0 and caps.agreement.rate_rel == 0.0
    else:
        assert caps.agreement.reason, "a backend that is not identical says why"
    if caps.streams:
        assert not caps.process_global_state   # a session lives in the caller's process


@pytest.mark.parametrize("name", on_new_networks(BACKENDS))
def test_analytic_regular_firing(name):
    """One cell, 3 nA, 2 ms refractory, dt = 1 ms, from rest (v_reset = v_rest). With exact integration
    V after k free steps is v_rest + R I (1 - exp(-k dt / tau_m)), so the first spike ends step
    k* = ceil(tau_m / dt ln(R I / (R I - (v_thresh - v_rest)))) and the next ones follow every
    ceil(tau_refrac / dt) + k* steps: spikes at k* dt + n (r + k*) dt."""
    be = backend(name, "analytic")
    p = LIFParameters(i_offset=3.0, tau_refrac=2.0)
    r_i = p.r_m * p.i_offset
    k_star = math.ceil(p.tau_m * math.log(r_i / (r_i - (p.v_thresh - p.v_rest))))
    period = math.ceil(p.tau_refrac) + k_star
    expected = k_star + period * np.arange(0, 200)
    expected = expected[expected <= 1000.0]
    t = be.run(single_cell(3.0, 2.0), None, 1000.0, [0])[0].spikes.times_ms
    tol = be.capabilities.agreement
    if tol.identical:
        assert np.array_equal(t, expected)
    else:
        assert abs(len(t) - len(expected)) <= tol.rate_rel * len(expected), (len(t), len(expected))


@pytest.mark.parametrize("name", BACKENDS)
def test_identical_draws_agree_with_native_as_declared(name):
    be = backend(name, "agreement")
    native = get_backend("native").run(NET, AGREEMENT_STIMULUS, 500.0, [4])[0]
    other = be.run(NET, AGREEMENT_STIMULUS, 500.0, [4])[0]
    tol = be.capabilities.agreement
    agree = spike_agreement(native.spikes, other.spikes, tolerance_ms=tol.tolerance_ms)
    assert native.spikes.count("Ref") > 500 and native.spikes.count("A") > 50   # the input arrived, A fired
    if tol.identical:
        assert agree["identical"], agree
    else:
        assert agree["shared_fraction"] >= tol.shared_fraction, agree
    assert other.backend == name and other.dt_ms == NET.dt and other.connections is not None


@pytest.mark.parametrize("name", on_new_networks(BACKENDS))
def test_given_connections_are_used(name):
    be = backend(name, "given_connections")
    given = prepare_inputs(NET, AGREEMENT_STIMULUS, 300.0, 3).connections   # seed 3's synapses, seed 4's rest
    native = get_backend("native").run(NET, AGREEMENT_STIMULUS, 300.0, [4], connections=[given])[0]
    other = be.run(NET, AGREEMENT_STIMULUS, 300.0, [4], connections=[given])[0]
    own = get_backend("native").run(NET, AGREEMENT_STIMULUS, 300.0, [4])[0]
    assert other.connections.n_synapses == given.n_synapses != own.connections.n_synapses
    tol = be.capabilities.agreement
    with_given = spike_agreement(native.spikes, other.spikes, tolerance_ms=tol.tolerance_ms)
    with_own = spike_agreement(own.spikes, other.spikes, tolerance_ms=tol.tolerance_ms)
    if tol.identical:
        assert with_given["identical"] and not with_own["identical"]
    else:
        assert with_given["shared_fraction"] > with_own["shared_fraction"]


@pytest.mark.parametrize("name", [n for n in BACKENDS if capabilities(n).supported_dt_ms is not None])
def test_an_unsupported_time_step_is_refused(name):
    be = backend(name, "dt")   # in its own process where declared: NEST and sPyNNaker must not share one
    net = Network(NET.populations, NET.projections, dt=0.5, sensor_population="Ref", name="paper")
    with pytest.raises(ConfigError, match=rf"dt = 0.5 ms is not supported by {name}; allowed: "):
        be.run(net, None, 20.0, [1])


@pytest.mark.parametrize("name", [n for n in BACKENDS if capabilities(n).streams])
def test_a_session_gives_the_spikes_of_a_run(name):
    """Uneven chunks at the stimulus' rates: the concatenated chunks are the run's spikes."""
    be = backend(name, "session")
    assert isinstance(be, Backend)
    stim = paper_protocol("paper-steps")
    run = be.run(NET, stim, 1200.0, [6])[0]
    session = be.open(NET, [6])
    assert isinstance(session, Session)
    session.warm_up()
    chunks, t = [], 0
    for n in [1, 7, 250, 3, 439, 500]:
        rates = stim.rate_hz_at(np.arange(t, t + n) * NET.dt)[None, :]
        chunks.append(session.advance(n, rate_hz=rates)[0])
        t += n
    dense = np.concatenate(chunks)
    step, cell = np.nonzero(dense)
    assert session.t_ms == 1200.0
    assert np.array_equal((step + 1) * NET.dt, run.spikes.times_ms) and np.array_equal(cell, run.spikes.senders)


def two_sources() -> Network:
    """The paper's network with a second Poisson population, ``Leg``, driving a LIF readout ``Hold``."""
    from scpg.model.network import Projection, Receptor

    pops = NET.populations + (Population("Leg", 10, CellType.SPIKE_SOURCE_POISSON), Population("Hold", 5))
    return Network(pops, NET.projections + (Projection("Leg", "Hold", 0.5, 1.0, Receptor.EXCITATORY),),
                   dt=NET.dt, sensor_population="Ref", name="two-sources")


@pytest.mark.parametrize("name", on_new_networks([n for n in BACKENDS if capabilities(n).streams]))
def test_each_source_population_takes_its_own_rate(name):
    """``source_rates_hz``: equal rates give the scalar rate's spikes exactly; each population then fires at its
    own rate, and its projection carries it (a leg's own sensor)."""
    from scpg.instantiation import source_rates_hz

    be = backend(name, "session")
    net = two_sources()
    plain, per_source = be.open(net, [4]), be.open(net, [4])
    same = source_rates_hz(net, {"Ref": 120.0, "Leg": 120.0})
    assert same.shape == (60,) and np.all(same == 120.0)
    for n in (5, 40, 155):
        assert np.array_equal(plain.advance(n, rate_hz=120.0), per_source.advance(n, source_rates_hz=same))
    sl = per_source.slices
    rates = source_rates_hz(net, {"Leg": 400.0}, default_hz=50.0)      # Ref 50 Hz, Leg 400 Hz
    chunk = np.concatenate([per_source.advance(250, source_rates_hz=rates)[0] for _ in range(4)])
    seconds = chunk.shape[0] * net.dt / 1000.0
    for pop, rate in (("Ref", 50.0), ("Leg", 400.0)):
        a, b = sl[pop]
        got = chunk[:, a:b].sum() / ((b - a) * seconds)
        n_spikes = rate * (b - a) * seconds
        assert abs(got - rate) < 4.0 * math.sqrt(n_spikes) / ((b - a) * seconds), (pop, got)   # 4 sd of a count
    a, b = sl["Hold"]
    quiet = np.concatenate([plain.advance(250, source_rates_hz=source_rates_hz(net, {}, default_hz=50.0))[0]
                            for _ in range(4)])                         # the same time, the leg silent
    assert chunk[:, a:b].sum() > quiet[:, a:b].sum() + 10          # the leg's rate reaches its readout
    with pytest.raises(ConfigError, match="source_rates_hz has shape"):
        per_source.advance(5, source_rates_hz=np.ones(3))
    with pytest.raises(ConfigError, match="'Nope' is not a SpikeSourcePoisson"):
        source_rates_hz(net, {"Nope": 1.0})


def test_an_outside_backend_registers_through_the_entry_point_group(monkeypatch):
    """A package that declares an ``scpg.backends`` entry point is found, listed and built by name."""
    import importlib.metadata as md

    from scpg.backends import registry

    plugin = registry.BackendSpec("plug-in", "scpg.backends.native", "NativeBackend",
                                  Capabilities(streams=True, package="scpg"), {"kernel": "numpy"})
    ep = md.EntryPoint("plug-in", "scpg.backends.native.engine:NATIVE", "scpg.backends")
    monkeypatch.setattr(md.EntryPoint, "load", lambda self: plugin if self.name == "plug-in" else
                        getattr(__import__(self.module, fromlist=["x"]), self.attr))
    real = md.entry_points
    monkeypatch.setattr(md, "entry_points", lambda **kw: list(real(**kw)) + [ep])
    registry.clear_cache()
    try:
        assert "plug-in" in registry.available_backends()
        be = registry.get_backend("plug-in")
        assert be.name == "plug-in" and be.kernel == "numpy" and registry.capabilities("plug-in").streams
    finally:
        monkeypatch.undo()
        registry.clear_cache()
    assert "plug-in" not in registry.available_backends()


@pytest.mark.parametrize("module", ["scpg.backends.brian", "scpg.backends.pynn", "scpg.backends.spinnaker_emulated",
                                    "scpg.backends.loihi_emulated"])
def test_every_model_parameter_has_a_translation(module):
    """Each translation table (our IF_curr_exp field -> the simulator's name, unit) covers every field."""
    import dataclasses
    import importlib

    if module == "scpg.backends.brian":
        pytest.importorskip("brian2", reason="brian2 is not installed (pip install 'scpg[brian2]')")
    table = importlib.import_module(module).TRANSLATION
    assert set(table) == {f.name for f in dataclasses.fields(LIFParameters)}
    assert all(name and unit for name, unit in table.values())
