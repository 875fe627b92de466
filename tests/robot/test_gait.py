"""Gait mapping: A/B spikes -> group drives, hip ramps, phases, online frequency, joint targets."""

import math

import numpy as np
import pytest

from scpg.errors import ConfigError
from scpg.robot.control.gait import GAITS, GaitParameters, Leg, MotorFilter, group_of, joint_targets

N = 100
DT = 1.0


def alternating_counts(period_ms: float, cycles: int, spikes_per_step: int = 3):
    """A bursts in the first half of each period, B in the second (counts per 1 ms step)."""
    t = np.arange(int(period_ms * cycles))
    a_on = (t % period_ms) < period_ms / 2
    return np.where(a_on, spikes_per_step, 0), np.where(a_on, 0, spikes_per_step)


def test_groups_are_the_stated_gaits():
    assert GAITS["biped"] == {"A": ("L",), "B": ("R",)}
    assert set(GAITS["trot"]["A"]) == {"LF", "RH"} and set(GAITS["trot"]["B"]) == {"RF", "LH"}
    assert set(GAITS["tripod"]["A"]) == {"L1", "R2", "L3"} and set(GAITS["tripod"]["B"]) == {"R1", "L2", "R3"}
    assert group_of("trot", "RH") == "A"
    with pytest.raises(ConfigError, match="leg = 'X' is not in gait 'trot'"):
        group_of("trot", "X")


def test_drive_follows_the_active_population():
    m = MotorFilter(GaitParameters(), N, N, DT)
    ca, cb = alternating_counts(160.0, 1)
    m.update(ca[:80], cb[:80])          # end of A's half: A's group swings
    assert m.drive("A")[0] > 0.8 and m.drive("B")[0] < -0.8
    m.update(ca[80:], cb[80:])          # end of B's half
    assert m.drive("A")[0] < -0.8
    silent = MotorFilter(GaitParameters(), N, N, DT)
    silent.update(np.zeros(50), np.zeros(50))
    assert silent.drive("A") == (0.0, 0.0)   # rate_floor_hz: silence is no command


def test_online_frequency_counts_bursts_of_a_and_b():
    period = 160.0   # ms: one A and one B burst -> 12.5 bursts per s
    m = MotorFilter(GaitParameters(), N, N, DT)
    m.update(*alternating_counts(period, 6))
    assert m.frequency_hz() == pytest.approx(2000.0 / period, rel=0.02)


def test_phase_advances_through_one_cycle():
    period = 160.0
    m = MotorFilter(GaitParameters(tau_hip_ms=period / 4), N, N, DT)
    ca, cb = alternating_counts(period, 5)
    m.update(ca[: int(4 * period)], cb[: int(4 * period)])
    phases = []
    for a, b in zip(ca[int(4 * period):], cb[int(4 * period):]):
        m.update([a], [b])
        phases.append(m.phase_rad("A"))
    unwrapped = np.unwrap(phases)
    assert unwrapped[-1] - unwrapped[0] == pytest.approx(2 * math.pi, abs=0.6)   # one turn per cycle
    assert np.all(np.diff(unwrapped) > -0.05)                                     # never runs backwards
    # B's phase is A's plus half a turn (anti-phase groups).
    assert (m.phase_rad("B") - m.phase_rad("A")) % (2 * math.pi) == pytest.approx(math.pi, abs=0.3)


def test_joint_targets_swing_one_group_and_stand_the_other():
    legs = (Leg("LF", "h1", "l1", "f1", hip_zero=0.1, lift_zero=1.0, hip_direction=-1.0, lift_direction=-1.0),
            Leg("RF", "h2", "l2", "f2", hip_zero=0.0, lift_zero=-1.0, hip_direction=1.0, lift_direction=1.0))
    params = GaitParameters(hip_amplitude_rad=0.3, lift_amplitude_rad=0.5)
    m = MotorFilter(params, N, N, DT)
    ca, cb = alternating_counts(160.0, 1)
    m.update(ca[:80], cb[:80])             # A active
    targets = joint_targets(legs, ("A", "B"), params, m)
    u, v = m.drive("A")
    assert targets[0] == pytest.approx(0.1 - 0.3 * v)         # LF hip moves forward (direction -1)
    assert targets[1] == pytest.approx(1.0 - 0.5 * u)         # LF lifted: towards its lift direction
    assert targets[3] == pytest.approx(-1.0)                  # RF (group B) stays at its stance angle
    assert v > 0.5


def test_parameters_are_validated():
    with pytest.raises(ConfigError, match="gait.hip_amplitude_rad = 4"):
        GaitParameters(hip_amplitude_rad=4.0)


def test_every_robot_has_exactly_the_legs_of_its_gait():
    from scpg.robot.specs import ROBOTS

    for spec in ROBOTS.values():
        assert sorted(leg.name for leg in spec.legs) == sorted(l for g in GAITS[spec.gait].values() for l in g)


def test_abduction_sweeps_the_feet_across_the_body_to_turn():
    from scpg.robot.control.gait import GaitParameters, LegGeometry
    from scpg.robot.specs import robot_spec

    spec = robot_spec("quadruped")
    geo = LegGeometry(spec.legs, spec.gait_parameters)
    assert geo.n_joints == 12 and spec.joint_names[8:] == ("abd_LF", "abd_RF", "abd_LH", "abd_RH")
    offsets, drives = np.array([0.0, 0.5, 0.5, 0.0]), np.ones(4)
    # every leg at the start of its stance (x = +1, foot forward): turning left, front feet to the left,
    # hind feet to the right, by turn_stride_m at full turn; they sweep to the other side through the stance
    start = 1.0 - 0.65 + 1e-9
    straight, _ = geo.targets(2 * np.pi * start, np.zeros(4), 0.65, drives, 1.0)
    left, _ = geo.targets(2 * np.pi * start, np.zeros(4), 0.65, drives, 1.0, turn=1.0)
    ik = spec.gait_parameters.leg_ik
    assert not straight[8:].any()
    assert np.allclose(left[8:], np.arctan2([ik.turn_stride_m, ik.turn_stride_m, -ik.turn_stride_m,
                                             -ik.turn_stride_m], ik.depth_m), atol=1e-6)
    end, _ = geo.targets(2 * np.pi * (1.0 - 1e-9), np.zeros(4), 0.65, drives, 1.0, turn=1.0)
    assert np.allclose(end[8:], -left[8:], atol=1e-6)
    assert offsets.size == 4
    with pytest.raises(ConfigError, match="abduction_joint need gait_parameters.leg_ik"):
        LegGeometry(spec.legs, GaitParameters())


@pytest.mark.parametrize("sync", ["cycle", "half-centre"])
def test_the_compiled_motor_filter_gives_the_python_loops_numbers_exactly(sync):
    """Bursting, noisy, silent and irregular A/B counts, in chunks of every length a control step gives."""
    rng = np.random.default_rng(11)
    params = GaitParameters(phase_sync=sync)
    fast, reference = MotorFilter(params, 50, 50, 0.1), MotorFilter(params, 50, 50, 0.1)
    t = np.arange(60_000)
    period = 1800 + 600 * np.sin(t / 9000.0)               # a drifting rhythm, uneven halves
    a_on = (t % period) < 0.6 * period
    ca = rng.poisson(np.where(a_on, 3.0, 0.2))
    cb = rng.poisson(np.where(a_on, 0.2, 2.0))
    ca[20_000:24_000] = cb[20_000:24_000] = 0                # silence
    cb[40_000:45_000] = 0                                     # A tonic
    k = 0
    while k < t.size:
        n = int(rng.integers(0, 130))
        fast.update(ca[k:k + n], cb[k:k + n])
        reference.update_reference(ca[k:k + n], cb[k:k + n])
        k += n
        for name in ("t_ms", "m_a", "m_b", "u", "v", "phase", "_side", "_ref", "_ref_t", "_burst_ms",
                     "_cycle_ref", "_cycle_ref_t"):
            assert getattr(fast, name) == getattr(reference, name), name
        assert list(fast.onsets_ms) == list(reference.onsets_ms)
    assert len(reference.onsets_ms) == 64 and reference._burst_ms[1] is not None   # it followed bursts


def numpy_trigonometry_is_the_c_librarys() -> bool:
    """Whether numpy's sin, cos, arccos and arctan2 give the C library's numbers here (numba's); on AVX-512 numpy may
    take its own vector code (SVML), which rounds differently in the last bit."""
    x, u = np.linspace(-7.0, 7.0, 2001), np.linspace(-1.0, 1.0, 2001)
    pairs = ((np.sin, math.sin, (x,)), (np.cos, math.cos, (x,)), (np.arccos, math.acos, (u,)),
             (np.arctan2, math.atan2, (x, x[::-1])))
    return all(np.array_equal(f(*a), np.array([g(*v) for v in zip(*(b.tolist() for b in a))])) for f, g, a in pairs)


@pytest.mark.parametrize("model", ["quadruped", "hexapod", "biped", "ant", "phantomx"])
def test_the_compiled_joint_targets_are_the_numpy_ones_number_for_number(model):
    """One compiled call per control step (scpg.robot.control.targets_jit) makes :meth:`LegGeometry.targets_numpy`'s
    numbers exactly: every IK (joint space, sagittal with abduction, sprawled with its twist), with and without the
    reflexes' correction and a turn, at phases, offsets, duties and drives drawn over their whole ranges. Where
    numpy's trigonometry is not the C library's (AVX-512), within 1e-12 rad: a few roundings of the last bit."""
    from types import SimpleNamespace

    from scpg.robot.control.gait import LegGeometry
    from scpg.robot.specs import robot_spec

    spec = robot_spec(model)
    geometry, n = LegGeometry(spec.legs, spec.gait_parameters), len(spec.legs)
    rng = np.random.default_rng(17)
    exact = numpy_trigonometry_is_the_c_librarys()
    for k in range(400):
        correction = None if k % 4 else SimpleNamespace(
            shift=rng.uniform(-0.1, 0.1, n), retract=rng.uniform(0.0, 0.2, n), extra_lift=rng.uniform(0.0, 0.3, n),
            extension=rng.uniform(-0.1, 0.1, n))
        args = (rng.uniform(-5.0, 60.0), rng.uniform(0.0, 1.0, n), rng.uniform(0.5, 0.85),
                rng.uniform(-1.2, 1.2, n) if k % 3 else np.full(n, rng.uniform(0.0, 1.0)), rng.uniform(0.0, 1.0),
                correction, 0.0 if k % 2 else rng.uniform(-1.0, 1.0))
        (targets, phases), (expected, expected_phases) = geometry.targets(*args), geometry.targets_numpy(*args)
        if exact:
            np.testing.assert_array_equal(targets, expected)
        else:   # pragma: no cover - where numpy vectorises its trigonometry
            np.testing.assert_allclose(targets, expected, rtol=0.0, atol=1e-12)
        np.testing.assert_array_equal(phases, expected_phases)
    assert geometry.n_joints == targets.size and np.ptp(targets) > 0.1      # real joint motion was compared
