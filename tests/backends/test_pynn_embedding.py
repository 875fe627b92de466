"""The sCPG inside a user's own PyNN script (:func:`scpg.backends.pynn.build`).

The user sets pyNN.nest up, builds the sCPG, adds populations of its own and runs; the sCPG's
spikes are those of ``scpg run --backend nest`` for the same seed, spike for spike. NEST runs in a
fresh interpreter of its own, as a user's script does: its kernel is process-global, and in a test
worker that other simulators' tests ran in before, ``sim.setup`` (NEST's ``ResetKernel``) crashed the
worker (seen with three workers). The checks below run in that interpreter (``in_own_process``).
"""

import importlib.util
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from scpg.backends.registry import get_backend
from scpg.errors import ConfigError
from scpg.experiments.run import RunOptions, resolve_run, run_config
from scpg.model.presets import preset
from scpg.sensors.schedule import constant, steps

needs_pynn = pytest.mark.skipif(importlib.util.find_spec("pyNN") is None, reason="pyNN is not installed")
needs_nest = pytest.mark.skipif(importlib.util.find_spec("nest") is None,
                                reason="nest-simulator is not installed (pip install 'scpg[nest]')")
pytestmark = [needs_pynn, needs_nest]

DURATION_MS = 1000.0


@pytest.fixture(scope="module")
def in_own_process():
    """``run(check)``: ``check(sim)`` in one fresh interpreter (spawned, not forked) for this module, with pyNN.nest
    as ``sim``; its exceptions (a failed assert) are raised here."""
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        yield lambda check: pool.submit(_with_nest, check).result()


def _with_nest(check):
    from scpg.backends.pynn import import_simulator

    return check(import_simulator("nest"))


def test_a_user_script_embeds_the_scpg_and_gets_the_cli_spikes(in_own_process):
    in_own_process(_embed_and_compare)


def _embed_and_compare(sim):
    from scpg.backends.pynn import PyNNNetwork, build

    net = preset("paper-v2")   # 2 ms delays from Ref: the shifted NEST source, Ref on from t = 0
    # the user's script: its own set-up, a population before and one after the sCPG, its own run
    sim.setup(timestep=net.dt, spike_precision="on_grid")
    noise = sim.Population(5, sim.SpikeSourcePoisson(rate=50.0), label="user noise")
    cpg = build(sim, net, 3, constant(90.0, "Hz"), DURATION_MS)
    assert isinstance(cpg, PyNNNetwork) and sim.get_current_time() == 0.0   # built, not run
    assert set(cpg.populations) == {"A", "B", "P1", "P2", "Ref"} and set(cpg.sources) == {"Ref"}
    assert {"A->A:excitatory", "A->A:inhibitory", "A->B:inhibitory", "Ref->P2:excitatory"} <= set(cpg.projections)
    readout = sim.Population(10, sim.IF_curr_exp(), label="user readout")
    sim.Projection(cpg.populations["A"], readout, sim.AllToAllConnector(),
                   sim.StaticSynapse(weight=0.05, delay=1.0), receptor_type="excitatory")
    sim.Projection(noise, readout, sim.AllToAllConnector(), sim.StaticSynapse(weight=0.1, delay=1.0))
    readout.record("spikes")
    sim.run(DURATION_MS)
    spikes = cpg.spikes()
    n_readout = sum(len(t) for t in readout.get_data("spikes").segments[0].spiketrains)
    sim.end()

    cli = run_config(resolve_run(RunOptions(preset="paper-v2", backend="nest", ref_rate=90.0,
                                            duration_ms=DURATION_MS, seed=3))).spikes
    assert np.array_equal(spikes.times_ms, cli.times_ms) and np.array_equal(spikes.senders, cli.senders)
    assert spikes.slices == cli.slices and spikes.duration_ms == cli.duration_ms == DURATION_MS
    native = get_backend("native").run(net, constant(90.0, "Hz"), DURATION_MS, [3])[0].spikes   # NEST's declared twin
    assert np.array_equal(spikes.times_ms, native.times_ms) and np.array_equal(spikes.senders, native.senders)
    assert spikes.count("A") > 50 and spikes.count("Ref") > 500 and spikes.count("B") > 50
    assert n_readout > 0   # the user's population was driven by A


def test_poisson_mode_follows_a_stepped_stimulus(in_own_process):
    in_own_process(_poisson_mode)


def _poisson_mode(sim):
    from scpg.backends.pynn import build, setup_kwargs

    net = preset("paper-v2").with_population_size(10, ("A", "B", "P1", "P2"))   # Ref keeps 50 cells
    sim.setup(**setup_kwargs(net))
    cpg = build(sim, net, 1, steps((0, 200), (0.0, 150.0), "Hz"), 400.0, input_mode="poisson")
    cpg.run()
    spikes = cpg.spikes()
    sim.end()
    t_ref, _ = spikes.population("Ref")
    assert spikes.duration_ms == 400.0
    assert not np.any(t_ref < 200.0) and np.sum(t_ref >= 200.0) > 200   # 50 cells x 150 Hz x 0.2 s = 1500


def test_a_session_at_another_time_step_is_refused(in_own_process):
    in_own_process(_other_time_step)


def _other_time_step(sim):
    from scpg.backends.pynn import build

    sim.setup(timestep=0.1)
    try:
        with pytest.raises(ConfigError, match=r"timestep=0.1.*dt = 1 ms"):
            build(sim, preset("paper"), 1, duration_ms=100.0)
    finally:
        sim.end()

