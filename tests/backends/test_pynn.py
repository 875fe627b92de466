"""The PyNN translation on NEST, NEURON and sPyNNaker's virtual board.

Each simulator runs in its own process (:class:`scpg.backends.isolated.IsolatedBackend`):
NEST and NEURON keep process-wide state and cannot share one.
"""

import importlib.util

import numpy as np
import pytest

from scpg.analysis.summary import summarize
from scpg.backends.isolated import IsolatedBackend
from scpg.backends.registry import get_backend
from scpg.errors import ConfigError
from scpg.experiments.compare import spike_agreement
from scpg.model import paper_network
from scpg.sensors import paper_protocol
from scpg.sensors.schedule import constant

NET = paper_network()
needs_pynn = pytest.mark.skipif(importlib.util.find_spec("pyNN") is None, reason="pyNN is not installed")
needs_nest = pytest.mark.skipif(importlib.util.find_spec("nest") is None,
                                reason="nest-simulator is not installed (pip install 'scpg[nest]')")
needs_neuron = pytest.mark.skipif(importlib.util.find_spec("neuron") is None,
                                  reason="neuron is not installed (pip install 'scpg[neuron]')")
needs_spinnaker = pytest.mark.skipif(importlib.util.find_spec("spynnaker") is None,
                                     reason="sPyNNaker is not installed (pip install 'scpg[spinnaker]')")


@needs_pynn
@needs_nest
def test_nest_identical_spikes_to_native_for_two_seconds():
    # NEST's iaf_psc_exp uses the same exact propagators and step order as the built-in engine.
    stim = paper_protocol("paper-steps")  # Ref silent in the first step: every source spike can be sent
    native = get_backend("native").run(NET, stim, 2000, [5])[0]
    nest = IsolatedBackend("nest").run(NET, stim, 2000, [5])[0]
    agree = spike_agreement(native.spikes, nest.spikes)
    assert agree["identical"], agree
    assert nest.info.get("dropped_source_spikes") == 0
    assert native.spikes.count("P2") > 0


@needs_pynn
@needs_nest
def test_nest_sends_the_first_step_source_spikes_through_a_one_step_later_source():
    """pyNN.nest cannot send a SpikeSourceArray spike at t = dt. With delays of 2 ms (paper-v2's) the
    source fires one step later through projections one step shorter: the same arrivals, so NEST and
    the native engine agree spike for spike with Ref on from t = 0 (before: apart from 8 ms on)."""
    from scpg.model.presets import preset

    net = preset("paper-v2")
    stim = constant(90.0, "Hz")
    native = get_backend("native").run(net, stim, 1000, [3])[0]
    nest = IsolatedBackend("nest").run(net, stim, 1000, [3])[0]
    assert nest.info.get("dropped_source_spikes") == 0
    assert native.spikes.population("Ref")[0].min() == net.dt   # there are first-step spikes to send
    agree = spike_agreement(native.spikes, nest.spikes)
    assert agree["identical"], agree


@needs_pynn
@needs_nest
def test_nest_reports_the_first_step_source_spikes_it_cannot_send():
    """With 1 ms delays (the graded preset's, and paper-v1's) there is no step to borrow: the first step's
    spikes are dropped, counted."""
    from scpg.model.presets import preset

    net = preset("paper")
    with pytest.warns(UserWarning, match="dropped"):
        r = get_backend("nest").run(net, constant(900.0, "Hz"), 20, [1])[0]
    assert r.info.get("dropped_source_spikes") > 0
    assert r.spikes.population("Ref")[0].min() > net.dt  # what NEST was given, not what was drawn


@needs_pynn
@needs_neuron
def test_neuron_agrees_statistically():
    # pyNN.neuron integrates V with NEURON's implicit Euler at dt = 1 ms (per-step decay 1/(1 + dt/tau_m)
    # = 0.857 instead of exp(-dt/tau_m) = 0.846) and detects threshold crossings between grid points, so
    # spike-for-spike identity is not expected. The rhythm must be the same kind: A and B alternate, and
    # the CPG frequency is within 30 % of the exact engines' (measured: within 20 %, docs/backends.md).
    stim = constant(90.0, "Hz")
    seeds = [3, 4, 5]
    neuron = IsolatedBackend("neuron").run(NET, stim, 3000, seeds)
    native = get_backend("native").run(NET, stim, 3000, seeds)
    f_neuron = np.mean([summarize(r, 300).frequency_hz for r in neuron])
    f_native = np.mean([summarize(r, 300).frequency_hz for r in native])
    assert abs(f_neuron - f_native) < 0.3 * f_native
    assert min(summarize(r, 300).alternation for r in neuron) > 0.8
    first = spike_agreement(native[0].spikes, neuron[0].spikes, tolerance_ms=1.0)
    assert first["shared_fraction"] > 0.3  # same draws: many spikes coincide within a step


@needs_pynn
@needs_spinnaker
def test_spinnaker_virtual_board_builds_maps_and_generates_data(spinnaker_home):
    r = IsolatedBackend("spinnaker").run(NET, paper_protocol("paper-steps"), 1200, [1])[0]
    assert r.info.get("virtual_board") is True and r.info.get("spikes_valid") is False
    assert {"A(0:99)", "B(0:99)", "P1(0:99)", "P2(0:99)", "Ref(0:49)"} <= set(r.info.get("vertices"))
    assert r.info.get("n_cores") >= 5
    assert r.info.get("data_spec_bytes") > 100_000  # synaptic matrices of ~60k synapses were written
    assert r.spikes.count("A") == 0  # a virtual board returns no spikes: said, not hidden
    # the ring-buffer statistic reaches the board as a sPyNNaker user sets it, on every LIF population
    from scpg.backends.spinnaker_emulated import DEFAULT_SPIKES_PER_SECOND, ring_buffer_shift

    ring = r.info.get("ring_buffers")
    assert set(ring) == {"A", "B", "P1", "P2"}
    assert all(v["spikes_per_second"] == DEFAULT_SPIKES_PER_SECOND != 30.0 for v in ring.values())
    assert all(len(v["shifts"]) == 2 and max(v["shifts"]) >= ring_buffer_shift(4.0) for v in ring.values())


@needs_pynn
@needs_spinnaker
def test_spinnaker_refuses_an_unsupported_time_step():
    net = NET.__class__(NET.populations, NET.projections, dt=0.5, sensor_population="Ref", name="paper")
    with pytest.raises(ConfigError, match=r"dt = 0.5 ms is not supported by spinnaker; allowed: 1, 0.1 ms"):
        get_backend("spinnaker").run(net, None, 100, [1])


def test_a_missing_simulator_names_the_extra_to_install():
    import sys

    from scpg.backends.base import Capabilities
    from scpg.backends.registry import register_backend, unregister_backend

    register_backend("fake-sim", "scpg_no_such_simulator", "Backend",
                     Capabilities(extra="fake", package="scpg-no-such-simulator"))
    try:
        with pytest.raises(ConfigError, match=r"backend = 'fake-sim' is not installed .*pip install 'scpg\[fake\]'"):
            get_backend("fake-sim")
        # The isolated form says the same without importing anything in this process.
        with pytest.raises(ConfigError, match=r"backend = 'fake-sim' is not installed \(no scpg-no-such-simulator\)"):
            IsolatedBackend("fake-sim")
        assert "scpg_no_such_simulator" not in sys.modules
    finally:
        unregister_backend("fake-sim")
