"""The engine against closed-form LIF results (PyNN scenario 2 style), for both kernels."""

import math

import numpy as np
import pytest

from scpg.backends.native import NativeBackend
from scpg.backends.native.kernels import KERNELS
from scpg.model import LIFParameters, Network, Population, Projection
from scpg.model.network import CellType, InitialVoltage

KERNEL_NAMES = sorted(KERNELS)


def single_cell(dt=0.1, **params):
    cell = Population("X", 1, CellType.IF_CURR_EXP, LIFParameters(**params))
    return Network((cell,), (), dt=dt, initial_voltage=InitialVoltage.REST, sensor_population=None)


@pytest.mark.parametrize("kernel", KERNEL_NAMES)
@pytest.mark.parametrize("i_offset", [2.25, 3.0, 10.0])
def test_first_spike_time(kernel, i_offset):
    p = LIFParameters(i_offset=i_offset)
    r_i = p.r_m * i_offset
    t_analytic = p.tau_m * math.log(r_i / (r_i - (p.v_thresh - p.v_rest)))
    dt = 0.01
    res = NativeBackend(kernel).run(single_cell(dt, i_offset=i_offset), None, 100.0, [0])[0]
    first = res.spikes.times_ms[0]
    # Exact integration: the crossing is detected at the end of the step that contains it.
    assert t_analytic <= first + 1e-9 < t_analytic + dt + 1e-9


@pytest.mark.parametrize("kernel", KERNEL_NAMES)
def test_regular_firing_period_includes_refractory_time(kernel):
    p = LIFParameters(i_offset=3.0, tau_refrac=2.0)
    r_i = p.r_m * 3.0
    period = p.tau_m * math.log(r_i / (r_i - (p.v_thresh - p.v_reset))) + p.tau_refrac
    dt = 0.01
    t = NativeBackend(kernel).run(single_cell(dt, i_offset=3.0, tau_refrac=2.0), None, 500.0, [0])[0].spikes.times_ms
    isi = np.diff(t)
    assert np.all(np.abs(isi - period) <= dt + 1e-9)


@pytest.mark.parametrize("kernel", KERNEL_NAMES)
def test_subthreshold_steady_state(kernel):
    session = NativeBackend(kernel).open(single_cell(0.1, i_offset=1.0), [0])
    session.advance(2000)  # 200 ms = 33 tau_m
    p = LIFParameters(i_offset=1.0)
    assert session.state.v[0, 0] == pytest.approx(p.v_rest + p.r_m * 1.0, abs=1e-9)


@pytest.mark.parametrize("kernel", KERNEL_NAMES)
@pytest.mark.parametrize("receptor, tau_attr", [("excitatory", "tau_syn_E"), ("inhibitory", "tau_syn_I")])
def test_charge_of_one_exponential_synapse(kernel, receptor, tau_attr):
    """One spike of weight w: I(t) = w exp(-t/tau_syn), and integral of (V - v_rest) = R w tau_syn."""
    dt, w = 0.05, 0.5
    cell = Population("X", 1, CellType.IF_CURR_EXP, LIFParameters(v_thresh=1e3))
    src = Population("S", 1, CellType.SPIKE_SOURCE_POISSON)
    net = Network((cell, src), (Projection("S", "X", 1.0, w, receptor, delay=dt),), dt=dt,
                  initial_voltage=InitialVoltage.REST, sensor_population="S")
    session = NativeBackend(kernel).open(net, [0])
    session.advance(1, rate_hz=1e3 / dt)  # p = 1: the source spikes in step 0
    p = net.population("X").parameters
    tau_s = getattr(p, tau_attr)
    current = session.state.i_e if receptor == "excitatory" else session.state.i_i
    session.advance(1)  # the weight arrives one step (the delay) later
    current = session.state.i_e if receptor == "excitatory" else session.state.i_i
    assert current[0, 0] == pytest.approx(w)
    dv = []
    for k in range(1, 4000):  # 200 ms, > 20 time constants
        session.advance(1)
        dv.append(session.state.v[0, 0] - p.v_rest)
        if k == 100:
            cur = (session.state.i_e if receptor == "excitatory" else session.state.i_i)[0, 0]
            assert cur == pytest.approx(w * math.exp(-100 * dt / tau_s), rel=1e-9)
    sign = 1 if receptor == "excitatory" else -1
    # Riemann sum of exact samples: error O(dt / tau) ~ 1 %.
    assert sign * np.sum(dv) * dt == pytest.approx(p.r_m * w * tau_s, rel=0.01)
