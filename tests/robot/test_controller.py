"""The controller alone: the FSR -> Ref chain, more foot force -> faster CPG, determinism, open loop."""

import numpy as np
import pytest

from scpg.analysis.summary import summarize
from scpg.errors import ConfigError
from scpg.robot.compose import ControllerConfig, FootSensors, SensorChain
from scpg.robot.control.controller import LoopTiming, SCPGController, gait_legs
from scpg.sensors.fsr import FSRModel
from scpg.sensors.mapping import SensorMapping


def controller(gait: str, feet=None, fsr=FSRModel(), **chain_and_config) -> SCPGController:
    """A bare controller on ``gait``'s legs, with its feet's FSRs (``ctrl.feet``) for :func:`drive`."""
    chain = {k: chain_and_config.pop(k) for k in ("mapping", "conditioning", "open_loop_voltage_v")
             if k in chain_and_config}
    legs = gait_legs(gait)
    timing = chain_and_config.pop("timing", LoopTiming())
    ctrl = SCPGController(legs, ControllerConfig(gait=gait, sensors=SensorChain(**chain), **chain_and_config),
                          timing=timing)
    ctrl.feet = FootSensors(fsr, tuple(leg.name for leg in legs), feet)
    return ctrl


def drive(ctrl, forces, seconds, dt_s=0.01):
    for _ in range(int(round(seconds / dt_s))):
        ctrl.step(dt_s, ctrl.feet.reading_v(np.asarray(forces, dtype=float)))
    return ctrl


def test_sensor_chain_force_to_voltage_to_rate():
    fsr, mapping = FSRModel(), SensorMapping()
    ctrl = controller("trot", fsr=fsr, mapping=mapping, feet=("LF", "RH"))
    drive(ctrl, [3.0, 0.0, 9.0, 0.0], 0.05)   # legs in GAITS order: LF, RH, RF, LH
    order = [leg.name for leg in ctrl.legs]
    forces = dict(zip(order, [3.0, 0.0, 9.0, 0.0]))
    expected_v = np.mean([fsr.voltage_v(forces["LF"]), fsr.voltage_v(forces["RH"])])
    assert ctrl.voltage_v == pytest.approx(expected_v)
    assert ctrl.ref_rate_hz == pytest.approx(mapping.rate_hz(expected_v))


def test_more_foot_force_raises_the_cpg_frequency():
    # 8 s of network time at time_scale 1; unloaded (0.1 N, below the FSR's 0.2 N: 0 V), light (2 N, 2.0 V)
    # and heavy (40 N, 4.65 V) feet on the same seed.
    freqs = {}
    for force in (0.1, 2.0, 40.0):
        ctrl = drive(controller("trot", seed=3), [force] * 4, 8.0)
        freqs[force] = summarize(ctrl.result(), 300.0).frequency_hz
    # Measured 9.6, 11.8 and 12.6 Hz (seed 4: 9.7, 11.7, 13.2); the sd over seeds is < 0.5 Hz at each
    # (docs/results/calibration), so margins of 1.5 and 0.4 Hz are safe.
    assert freqs[2.0] > freqs[0.1] + 1.5
    assert freqs[40.0] > freqs[2.0] + 0.4


def test_an_inverting_conditioning_stage_makes_more_force_lower_the_cpg_frequency():
    from scpg.sensors.fsr import SensorConditioning

    fsr, inv = FSRModel(), SensorConditioning(gain=-1.0, offset_v=5.0)
    freqs = {}
    for force in (0.1, 40.0):
        ctrl = drive(controller("trot", seed=3, conditioning=inv), [force] * 4, 8.0)
        assert ctrl.state().fsr_voltage_v == pytest.approx(fsr.voltage_v(force))
        assert ctrl.voltage_v == pytest.approx(5.0 - fsr.voltage_v(force))      # what Ref's mapping is given
        freqs[force] = summarize(ctrl.result(), 300.0).frequency_hz
    # the same seed as above with the readings mirrored (5 V and 0.35 V): about 12.6 against 9.6 Hz
    assert freqs[0.1] > freqs[40.0] + 1.5


def test_same_seed_same_spikes_and_open_loop_ignores_the_feet():
    def spikes(forces, open_loop=None):
        c = drive(controller("biped", seed=5, open_loop_voltage_v=open_loop), forces, 2.0)
        s = c.result().spikes
        return s.times_ms, s.senders

    t1, s1 = spikes([5.0, 5.0])
    t2, s2 = spikes([5.0, 5.0])
    assert np.array_equal(t1, t2) and np.array_equal(s1, s2)
    o1 = spikes([0.0, 0.0], open_loop=2.0)
    o2 = spikes([50.0, 50.0], open_loop=2.0)
    assert np.array_equal(o1[0], o2[0]) and np.array_equal(o1[1], o2[1])


def test_time_scale_slows_the_network_clock():
    ctrl = controller("trot")
    slow = controller("trot", timing=LoopTiming(time_scale=4.0))
    drive(ctrl, [1.0] * 4, 1.0)
    drive(slow, [1.0] * 4, 1.0)
    assert ctrl.network_t_ms == pytest.approx(1000.0)
    assert slow.network_t_ms == pytest.approx(250.0)


def test_bad_sensor_feet_and_voltage_are_named():
    from scpg.errors import ConfigError

    with pytest.raises(ConfigError, match="sensor_feet entry 'XX' is not a leg"):
        controller("trot", feet=("XX",))
    with pytest.raises(ConfigError, match="sensor_feet = 'LF,LF' names a leg twice"):
        controller("trot", feet=("LF", "LF"))
    from scpg.robot.config import legs_list

    assert legs_list("") is None and legs_list(None) is None and legs_list("LF, RH") == ("LF", "RH")
    for text, words in (("LF,", "has an empty item"), ("LF,LF", "names LF twice")):     # both were taken
        with pytest.raises(ConfigError, match=f"sensor_feet = '{text}' {words}"):
            legs_list(text)
    with pytest.raises(ConfigError, match=r"open_loop_voltage_v = 7.0 V is out of range"):
        controller("trot", open_loop_voltage_v=7.0)
    ctrl = controller("trot")
    with pytest.raises(ConfigError, match=r"sensor voltage = -1.0 V is out of range; allowed: \[0, 5\] V"):
        ctrl.step(0.01, -1.0)


def test_a_locked_network_is_detected_reported_and_recovered():
    """paper-v1, seed 26, the sensor held at 5 V: A locks on (tonic) after about a second and stays so
    (tests/paper/test_robustness.py). The guard finds no A/B switch for 500 ms, reports it and resets
    the network's state; the rhythm comes back (the preset re-locks now and then: each time again)."""
    from scpg.model.presets import preset
    from scpg.robot.control.controller import LockGuard

    def switches_after(ctrl, t_ms):
        on = np.array(ctrl.motor.onsets_ms)
        return on[on > t_ms]

    kw = dict(network=preset("paper-v1"), seed=26, open_loop_voltage_v=5.0)
    locked = drive(controller("trot", guard=None, **kw), [0.0] * 4, 8.0)
    assert len(switches_after(locked, 2000.0)) == 0 and not locked.lockups     # no guard: frozen for 6 s
    for action in ("reset", "clamp"):
        ctrl = drive(controller("trot", guard=LockGuard(action=action), **kw), [0.0] * 4, 8.0)
        late = switches_after(ctrl, 2000.0)
        gaps = np.diff(np.concatenate([[2000.0], late, [8000.0]]))
        assert len(late) > 20 and gaps.max() < 1000.0, (action, len(late), gaps.max())   # it walks again
        first = ctrl.lockups[0]
        assert first["action"] == action and first["state"] == "A tonic" and 1000.0 < first["network_t_ms"] < 2000.0
        assert first["since_switch_ms"] > 500.0 and ctrl.state().lockups == len(ctrl.lockups)


def test_a_reset_that_re_enters_the_lock_escalates_to_clamping():
    """paper-v2, validation seed 50088, 5 V held: A and B burst in phase, so the motor never switches.
    A reset brings one switch and the lock again; the second loss within ``relock_ms`` resets and clamps
    Ref to 0 Hz for 300 ms, and the rhythm stays. The online frequency of the frozen network reads what
    it is (a few switches per second), not the last healthy value."""
    from scpg.model.presets import preset
    from scpg.robot.control.controller import LockGuard

    kw = dict(network=preset("paper-v2"), seed=50088, open_loop_voltage_v=5.0)
    frozen = drive(controller("trot", guard=None, **kw), [0.0] * 4, 10.0)
    on = np.array(frozen.motor.onsets_ms)
    assert np.sum(on > 2000.0) < 30 and frozen.state().cpg_frequency_hz < 5.0
    ctrl = drive(controller("trot", guard=LockGuard(), **kw), [0.0] * 4, 10.0)
    actions = [(e["action"], e["level"]) for e in ctrl.lockups]
    assert actions[:2] == [("reset", 0), ("reset+clamp", 1)], actions
    assert ctrl.lockups[1]["clamp_ms"] == 300.0
    last = ctrl.lockups[-1]["network_t_ms"] + ctrl.lockups[-1]["clamp_ms"]
    late = np.array(ctrl.motor.onsets_ms)
    late = late[late > last]
    assert len(late) > 40 and np.diff(late).max() < 400.0               # alternating again, for good
    assert 10.0 < ctrl.state().cpg_frequency_hz < 16.0


def test_the_escalation_ladder_doubles_the_clamp_up_to_its_cap():
    from scpg.robot.control.controller import LockGuard

    g = LockGuard(clamp_ms=300.0, max_clamp_ms=1000.0)
    assert g.recovery(0, True) == (True, 0.0) and g.recovery(0, False) == (False, 300.0)
    assert [g.recovery(k, True)[1] for k in (1, 2, 3, 4)] == [300.0, 600.0, 1000.0, 1000.0]
    assert LockGuard(action="clamp").recovery(0, True) == (False, 300.0)
    with pytest.raises(ConfigError, match="max_clamp_ms"):
        LockGuard(clamp_ms=500.0, max_clamp_ms=100.0)


def test_the_guard_stays_quiet_on_a_healthy_rhythm():
    ctrl = drive(controller("trot", seed=3), [2.0] * 4, 8.0)
    assert ctrl.lockups == [] and summarize(ctrl.result(), 300.0).rhythm.healthy


def test_the_guard_is_chosen_by_name_and_a_bad_name_is_refused(capsys, tmp_path):
    from scpg.cli import main
    from scpg.errors import ConfigError
    from scpg.robot.control.controller import LockGuard, lock_guard

    assert lock_guard("off") is None and lock_guard("clamp") == LockGuard(action="clamp")
    with pytest.raises(ConfigError, match="lock_guard = 'sometimes' is not allowed; allowed: 'reset', 'clamp', 'off'"):
        lock_guard("sometimes")
    assert main(["robot", "--lock-guard", "sometimes", "--no-video", "--duration-s", "0.1",
                 "--out", str(tmp_path / "x")]) == 2
    assert "lock_guard = 'sometimes' is not allowed" in capsys.readouterr().err
