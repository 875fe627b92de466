"""Per-leg feedback on the rhythm (docs/robots.md, "Reflexes"): each rule on its own, then on a robot."""

import math

import numpy as np
import pytest

from scpg.errors import ConfigError
from scpg.robot.control.reflexes import Reflexes, ReflexParameters, leg_neighbours, reflex_parameters

QUAD = ("LF", "RF", "LH", "RH")
DUTY = 0.65                       # the trot's duty factor: swing for phase < 0.35
NOMINAL_N = 12.0                  # a foot's nominal stance load, N


def reflexes(**changes) -> Reflexes:
    return Reflexes(ReflexParameters(**changes), QUAD, NOMINAL_N)


def test_neighbours_are_the_legs_beside_and_opposite():
    assert leg_neighbours(QUAD) == ((1, 2), (0, 3), (0, 3), (1, 2))
    hexapod = ("L1", "L2", "L3", "R1", "R2", "R3")
    nb = dict(zip(hexapod, leg_neighbours(hexapod)))
    assert [hexapod[j] for j in nb["L2"]] == ["L1", "L3", "R2"]
    assert [hexapod[j] for j in nb["R1"]] == ["L1", "R2"]
    assert leg_neighbours(("L", "R")) == ((1,), (0,))
    assert leg_neighbours(("front", "back")) == ((), ())


def test_a_loaded_leg_at_lift_off_holds_while_a_light_one_goes():
    r = reflexes(tegotae_per_s=0.0)
    phase = np.array([0.97, 0.97, 0.6, 0.6])            # LF, RF about to lift; LH, RH mid-stance
    forces = np.array([30.0, 2.0, 8.0, 8.0])            # LF carries 62 % of the load, RF 4 %
    r.update(0.01, 0.01, phase, DUTY, forces)
    assert r.shift[0] == pytest.approx(-0.01)           # held: it stood still while the rhythm moved 0.01
    assert r.shift[1] == 0.0                            # light, and its neighbours stand: it lifts on time
    assert r.counts.holds == 1


def test_a_leg_waits_for_a_neighbour_in_swing():
    r = reflexes(tegotae_per_s=0.0)
    phase = np.array([0.97, 0.2, 0.6, 0.6])             # RF (a neighbour of LF) in mid-swing, unloaded
    r.update(0.01, 0.01, phase, DUTY, np.array([10.0, 0.0, 10.0, 10.0]))   # LF carries only an equal share
    assert r.shift[0] == pytest.approx(-0.01)


def test_the_hold_is_bounded_and_relaxes_back_to_the_rhythm():
    r = reflexes(tegotae_per_s=0.0, hold_max=0.05)
    for _ in range(20):
        r.update(0.01, 0.01, np.array([0.99, 0.5, 0.5, 0.5]), DUTY, np.array([30.0, 5.0, 5.0, 5.0]))
    assert r.shift[0] == pytest.approx(-0.05)
    for _ in range(200):                                 # unloaded, away from lift-off: back toward 0
        r.update(0.01, 0.01, np.array([0.5, 0.5, 0.5, 0.5]), DUTY, np.zeros(4))
    assert abs(r.shift[0]) < 0.05 * math.exp(-2.0 / 0.4) * 1.01


def test_tegotae_takes_an_early_landing_into_stance_and_keeps_a_late_stance_down():
    r = reflexes(load_share=10.0, hold_window=0.0, return_tau_s=100.0)
    phase = np.array([0.30, 0.90, 0.68, 0.5])           # LF late swing, RF late stance, LH mid-stance
    r.update(0.01, 0.01, phase, DUTY, np.full(4, NOMINAL_N))
    assert r.shift[0] > 0                               # a foot that lands early moves on into stance
    assert r.shift[1] < 0                               # a loaded leg at the end of its stance waits
    assert abs(r.shift[2]) < 0.1 * abs(r.shift[1])      # at mid-stance (0.35 + 0.325) the load hardly moves it
    r0 = reflexes(load_share=10.0, hold_window=0.0)
    r0.update(0.01, 0.01, phase, DUTY, np.zeros(4))     # no load, no correction
    assert not r0.shift.any()


def test_a_swing_foot_that_hits_something_lifts_higher_and_retracts():
    r = reflexes()
    phase = np.array([0.15, 0.15, 0.6, 0.6])            # LF, RF mid-swing (0.43 of it)
    for _ in range(5):
        r.update(0.01, 0.01, phase, DUTY, np.array([8.0, 0.0, 12.0, 12.0]))   # LF's foot meets an obstacle
    lift, retract = r.swing_changes(phase, DUTY)
    assert lift[0] > 0.8 * r.params.stumble_lift and retract[0] > 0.8 * r.params.stumble_retract
    assert lift[1] == retract[1] == 0.0 and not lift[2:].any()      # the free swing and the stance legs
    assert r.counts.stumbles == 1                                    # one stumble, however long the contact
    for _ in range(100):
        r.update(0.01, 0.01, phase, DUTY, np.zeros(4))
    assert r.swing_changes(phase, DUTY)[0][0] < 0.02                # faded after 4 decay times
    off = Reflexes(ReflexParameters(stumble=False), QUAD, NOMINAL_N)
    off.update(0.01, 0.01, phase, DUTY, np.array([8.0, 0.0, 12.0, 12.0]))
    assert not off.swing_changes(phase, DUTY)[0].any() and off.counts.stumbles == 0


def test_posture_rules_lengthen_loaded_and_low_side_legs():
    r = reflexes(weight_tau_s=0.01)
    stance = np.full(4, 0.6)
    r.update(0.1, 0.01, stance, DUTY, np.full(4, NOMINAL_N))         # the feet carry twice the robot's weight
    ext = r.extension(stance, DUTY)
    assert np.allclose(ext, r.params.load_extension, rtol=1e-3)      # twice the unloaded weight (low-passed): one step up
    r = reflexes(weight_tau_s=0.01)
    r.update(0.1, 0.01, stance, DUTY, np.full(4, NOMINAL_N / 2), attitude_rad=(0.1, 0.0))   # left side up
    ext = r.extension(stance, DUTY)
    assert ext[1] > 0 > ext[0] and ext[3] > 0 > ext[2]               # right legs longer, left ones shorter
    # the first 0.1 s of a tilt, against its mean over attitude_tau_s (2 s)
    assert ext[1] == pytest.approx(r.params.attitude_gain * 0.1 * math.exp(-0.1 / r.params.attitude_tau_s))
    r.update(0.1, 0.01, stance, DUTY, np.full(4, NOMINAL_N / 2), attitude_rad=(0.0, 1.0))   # nose far down
    ext = r.extension(stance, DUTY)
    assert ext[0] == pytest.approx(r.params.attitude_max) and ext[2] == pytest.approx(-r.params.attitude_max)
    assert not r.extension(np.full(4, 0.1), DUTY).any()              # swing legs: no attitude reflex
    for _ in range(300):                                             # a steady slope, 30 s: accepted
        r.update(0.1, 0.01, stance, DUTY, np.full(4, NOMINAL_N / 2), attitude_rad=(0.0, 0.17))
    assert np.abs(r.extension(stance, DUTY)).max() < 1e-3


def test_modes_and_parameters_are_checked():
    assert reflex_parameters("none") is None
    assert reflex_parameters("load").stumble is False and reflex_parameters("full").stumble is True
    with pytest.raises(ConfigError, match="reflexes = 'some'.*'none', 'load', 'full'"):
        reflex_parameters("some")
    with pytest.raises(ConfigError, match="reflexes.hold_max"):
        ReflexParameters(hold_max=0.9)


def test_a_config_with_reflexes_needs_the_phase_mapping():
    from scpg.robot.config import WalkConfig

    with pytest.raises(ConfigError, match="reflexes = 'full' needs mapping = 'phase'"):
        WalkConfig(model="quadruped", reflexes="full", mapping="drive")
    with pytest.raises(ConfigError, match="reflexes = 'all' is not allowed"):
        WalkConfig(reflexes="all")


@pytest.mark.robot
@pytest.mark.parametrize("seed", [11, 12])
def test_reflexes_carry_the_hexapod_further_on_a_rough_floor(seed):
    from scpg.robot.config import WalkConfig
    from scpg.robot.simulation.measures import summarize_walk
    from scpg.robot.simulation.run import walk

    def walk_on(reflexes):
        # paper-v3's rhythm, which these seeds were measured with (the reflexes, not the preset, are under test)
        return summarize_walk(walk(WalkConfig(model="hexapod", duration_s=10.0, seed=seed, roughness_m=0.02,
                                              reflexes=reflexes, preset="paper-v3")))

    plain, full = walk_on("none"), walk_on("full")
    # measured on this 2 cm RMS floor: 1.41 -> 1.68 m (seed 11) and 0.30 -> 1.32 m (seed 12) along the heading,
    # the worst leg's slip 0.28 -> 0.18 and 1.92 -> 0.26 of the distance; no falls either way. With the line held
    # at every physics step, seed 12 without reflexes jams in the floor (-0.002 m: no slip fraction, nothing was
    # walked) and with them walks 1.37 m, slip 0.31
    assert full["distance_along_heading_m"] > 1.1 * plain["distance_along_heading_m"]
    plain_slip = plain["gait_quality"]["slip_fraction"]
    assert full["gait_quality"]["slip_fraction"] < (math.inf if plain_slip is None else plain_slip)
    assert full["falls"] == 0
    assert full["reflexes"]["mode"] == "full" and full["reflexes"]["hold_steps"] > 0 and full["reflexes"]["stumbles"] > 0
    assert plain["reflexes"] == {"mode": "none"}
    fr = plain["fall_response"]
    assert fr["falls"] == plain["falls"] == len(fr["t_s"]) and 0 <= fr["recovered"] <= fr["falls"]


def test_a_robot_put_back_keeps_its_load_but_not_its_tilt():
    r = reflexes(weight_tau_s=0.01)
    stance = np.full(4, 0.6)
    r.update(0.1, 0.01, stance, DUTY, np.full(4, NOMINAL_N), attitude_rad=(0.3, 0.0))    # loaded, tilted
    r.reset(keep_weight=True)                      # after a fall: the payload is still on its back
    assert np.allclose(r.extension(stance, DUTY), r.params.load_extension, rtol=1e-3)   # no tilt reflex left
    assert not r.shift.any() and not r.stumble.any()
    r.reset()                                      # a new walk
    assert not r.extension(stance, DUTY).any()


@pytest.mark.robot
def test_a_robot_that_keeps_falling_stands_safely_with_the_fall_guard():
    from scpg.robot.config import WalkConfig
    from scpg.robot.simulation.measures import summarize_walk
    from scpg.robot.simulation.run import walk

    def heavy(guard):        # two body masses on the quadruped's Solo-class knees: it cannot trot with them
        w = walk(WalkConfig(model="quadruped", duration_s=14.0, seed=3, payload_kg=4.88, fall_guard=guard,
                            preset="paper-v3"))   # the rhythm these falls were measured with: the guard is under test
        return w, summarize_walk(w)

    w, s = heavy("stand")
    fr = s["fall_response"]
    # measured (seed 3): falls at 4.36, 6.08 and 7.80 s, then it stands for 6.2 s, every foot loaded, body at 0.22 m
    assert s["falls"] == 3 and fr["guard"] == "stand" and fr["stood_at_s"] == pytest.approx(fr["t_s"][-1], abs=0.011)
    k = int(round((fr["stood_at_s"] + 1.5) / 0.01))           # the drive fades over 0.3 s: settled by 1.5 s on
    moved = np.hypot(w.traces["x_m"][-1] - w.traces["x_m"][k], w.traces["y_m"][-1] - w.traces["y_m"][k])
    assert moved < 0.3 and (w.traces["foot_force_n"][-1] > 0.5).all()
    _, off = heavy("off")
    assert off["falls"] > 3 and off["fall_response"]["stood_at_s"] is None     # without the guard it falls on


def test_the_controller_takes_one_input_and_hands_the_legs_numbers():
    """``step(dt_s, reading_v, proprio)``: with reflexes the body's feel is required, as one value; the reflexes
    answer with a ReflexCorrection (numbers per leg) and the leg geometry makes the targets from those numbers."""
    from scpg.robot.compose import ControllerConfig
    from scpg.robot.control.controller import Proprioception, SCPGController
    from scpg.robot.control.gait import LegGeometry
    from scpg.robot.control.reflexes import ReflexCorrection
    from scpg.robot.specs import robot_spec

    spec = robot_spec("quadruped")
    config = ControllerConfig(gait="trot", reflexes=ReflexParameters(), keep_spikes=False).resolved(spec)
    ctrl = SCPGController(spec.legs, config, spec.gait_parameters, config.timing, NOMINAL_N)
    with pytest.raises(ConfigError, match="proprio = None: the reflexes need each foot's force"):
        ctrl.step(0.01, 1.0)
    forces = np.array([20.0, 1.0, 1.0, 20.0])
    for _ in range(100):
        ctrl.step(0.01, 1.0, Proprioception(forces, (0.05, -0.02)))
    # The same step taken by hand: the reflexes' numbers, then the geometry, give the controller's targets.
    twin = Reflexes(config.reflexes, tuple(leg.name for leg in spec.legs), NOMINAL_N)
    twin.shift, twin.stumble = ctrl.reflexes.shift.copy(), ctrl.reflexes.stumble.copy()
    twin._weight_n, twin._mean_attitude = ctrl.reflexes._weight_n, ctrl.reflexes._mean_attitude.copy()
    phase_before = ctrl.motor.phase
    targets = ctrl.step(0.01, 1.0, Proprioception(forces, (0.05, -0.02)))
    offsets, _ = ctrl.blend.at(ctrl.network_t_ms)
    step = (ctrl.motor.phase - phase_before) / (2.0 * math.pi)
    geometry = LegGeometry(spec.legs, spec.gait_parameters)
    c = twin.correct(0.01, step, geometry.leg_phases(ctrl.motor.phase, offsets), ctrl.duty_factor, forces,
                     (0.05, -0.02))
    assert isinstance(c, ReflexCorrection) and c.shift.shape == (4,)
    by_hand, _ = geometry.targets(ctrl.motor.phase, offsets, ctrl.duty_factor, ctrl.drive.per_leg(ctrl._sides),
                                  ctrl.drive.lift_scale, c, ctrl.turn)
    np.testing.assert_array_equal(by_hand, targets)
    assert np.any(c.shift != 0.0)                      # the loaded legs were corrected: the test sees reflexes act
