"""Pattern formation: the continuous network phase, any gait's leg phases, online gait switching, the drive."""

import math

import numpy as np
import pytest

from scpg.errors import ConfigError
from scpg.robot.control.gait import PHASE_RUN_ON, GaitParameters, MotorFilter
from scpg.robot.control.pattern import (
    GAIT_PATTERNS,
    ROBOT_GAITS,
    Command,
    DriveFilter,
    GaitBlend,
    Steering,
    gait_pattern,
    leg_trajectory,
    parse_commands,
)

N, DT = 100, 1.0


def counts(pattern_ms):
    """Spike counts per 1 ms step of A and B from ``[(population, length_ms), ...]`` (3 spikes per step)."""
    a, b = [], []
    for pop, length in pattern_ms:
        a += [3 if pop == "A" else 0] * length
        b += [3 if pop == "B" else 0] * length
    return np.array(a), np.array(b)


def tracked_phase(pattern_ms, sync="cycle"):
    m = MotorFilter(GaitParameters(phase_sync=sync), N, N, DT)
    a, b = counts(pattern_ms)
    out = []
    for ca, cb in zip(a, b):
        m.update([ca], [cb])
        out.append(m.phase)
    return m, np.array(out)


def test_phase_is_continuous_never_backwards_and_locks_to_the_onsets():
    # A and B bursts of uneven lengths with jitter: 70-90 ms.
    rng = np.random.default_rng(3)
    pattern = [(p, int(rng.integers(70, 91))) for _ in range(20) for p in "AB"]
    m, phase = tracked_phase(pattern)
    step = np.diff(phase)
    assert step.min() >= 0.0                                   # never runs backwards
    # No jump: the largest step is the clip, 3 pi per burst length (>= 70 ms), per ms; a snap would be ~1 rad.
    assert step.max() <= 3 * math.pi / 65.0
    # Locked: 20 ms into each burst (after the first cycles) the phase is where a clock started at the onset
    # (0 for A, pi for B) running at pi per 80 ms would be. Tolerance 0.7 rad: the burst lengths jitter by
    # +-10 ms (+-0.39 rad), and a burst is detected 14 ms late (absorbed with tau_phase 30 ms); measured <= 0.5.
    t = np.cumsum([0] + [length for _, length in pattern])
    for k in range(4, len(pattern)):
        target = (0.0 if pattern[k][0] == "A" else math.pi) + math.pi * 20 / 80
        err = (phase[t[k] + 20] - target + math.pi) % (2 * math.pi) - math.pi
        assert abs(err) < 0.7, (k, err)
    # One turn per A+B cycle on average.
    cycles = (phase[-1] - phase[t[4]]) / (2 * math.pi)
    assert cycles == pytest.approx((len(pattern) - 4) / 2, abs=0.6)


@pytest.mark.parametrize("sync, waits_at", [("half-centre", PHASE_RUN_ON * math.pi),
                                            ("cycle", (PHASE_RUN_ON + 1) * math.pi - 2 * math.pi)])
def test_phase_stops_when_the_network_stops_switching(sync, waits_at):
    m, phase = tracked_phase([(p, 80) for _ in range(6) for p in "AB"] + [("A", 600)], sync)
    locked = phase[-300:]
    assert np.ptp(locked) < 1e-9                 # still: the legs hold, they do not keep stepping
    # Waiting for the next onset (B's; in cycle mode A's), a quarter of a half-turn on (PHASE_RUN_ON) so that an
    # on-time onset needs no catch-up.
    assert (locked[-1] % (2 * math.pi)) == pytest.approx(waits_at, abs=0.1)


def test_the_cycle_phase_is_uniform_when_the_bursts_are_uneven():
    # the paper's network bursts about 107 ms in A and 70 ms in B (measured in a quadruped walk)
    pattern = [(p, 107 if p == "A" else 70) for _ in range(14) for p in "AB"]
    t = np.cumsum([0] + [length for _, length in pattern])
    for sync, at_b in (("cycle", 2 * math.pi * 107 / 177), ("half-centre", math.pi)):
        _, phase = tracked_phase(pattern, sync)
        for k in range(9, len(pattern), 2):                      # B's onsets, after the first cycles
            # 40 ms on, where the onset (detected 14 ms late) has been absorbed: measured within 0.1 rad
            err = (phase[t[k] + 40] - at_b - 40 * (2 * math.pi / 177 if sync == "cycle" else math.pi / 70)
                   + math.pi) % (2 * math.pi) - math.pi
            assert abs(err) < 0.25, (sync, k, err)


def test_leg_trajectory_is_continuous_with_the_stated_duty_factor():
    p = np.linspace(0.0, 1.0, 20001)
    for duty in (0.5, 0.6, 0.75, 5 / 6):
        x, z = leg_trajectory(p, duty)
        assert np.max(np.abs(np.diff(x))) < 1e-3 and np.max(np.abs(np.diff(z))) < 1e-3   # no jumps
        assert np.mean(z == 0.0) == pytest.approx(duty, abs=1e-3)                        # stance: foot down
        stance = p >= 1 - duty
        assert np.allclose(np.diff(x[stance]), -2.0 / duty * (p[1] - p[0]))              # constant sweep: no slip
        assert x.min() == pytest.approx(-1.0) and x.max() == pytest.approx(1.0) and z.max() == pytest.approx(1.0)


def test_every_robot_has_its_gaits_and_every_gait_covers_the_legs():
    from scpg.robot.specs import ROBOTS

    assert ROBOT_GAITS == {"quadruped": ("trot", "walk", "pace", "bound"),
                           "hexapod": ("tripod", "tetrapod", "wave"), "biped": ("biped",),
                           "ant": ("trot", "walk", "pace", "bound"), "phantomx": ("tripod", "tetrapod", "wave")}
    for spec in ROBOTS.values():
        assert spec.gait == ROBOT_GAITS[spec.name][0]
        for name in ROBOT_GAITS[spec.name]:
            offsets = gait_pattern(name).offsets_of([l.name for l in spec.legs])
            assert offsets.shape == (len(spec.legs),)
    walk = gait_pattern("walk")                    # the lateral sequence: LF, RH, RF, LH
    assert sorted(walk.offsets, key=walk.offsets.get) == ["LF", "RH", "RF", "LH"]
    wave = gait_pattern("wave")                    # at most one leg in swing: duty 5/6, six distinct offsets
    assert len(set(wave.offsets.values())) == 6 and wave.duty_factor == pytest.approx(5 / 6)
    with pytest.raises(ConfigError, match="gait = 'gallop' is not allowed"):
        gait_pattern("gallop")
    with pytest.raises(ConfigError, match="leg = 'L1' is not in gait 'trot'"):
        GAIT_PATTERNS["trot"].offsets_of(["L1"])


def test_gait_switch_moves_every_offset_the_short_way_without_jumps():
    legs = ("LF", "RF", "LH", "RH")
    blend = GaitBlend(gait_pattern("trot"), legs)
    blend.switch(gait_pattern("walk"), now_ms=1000.0, transition_ms=500.0)
    ts = np.arange(900.0, 1700.0, 1.0)
    offs = np.array([blend.at(t)[0] for t in ts])
    duty = np.array([blend.at(t)[1] for t in ts])
    assert np.all(offs[ts <= 1000] == gait_pattern("trot").offsets_of(legs))
    assert np.allclose(offs[-1] % 1.0, gait_pattern("walk").offsets_of(legs))
    assert np.max(np.abs(np.diff(offs, axis=0))) <= 0.25 / 500 + 1e-12    # the largest move is a quarter cycle
    assert duty[0] == 0.65 and duty[-1] == 0.75 and np.all(np.diff(duty) >= 0)


def test_command_drives_turn_and_stand():
    assert Command(1.0, 0.0).drives() == (1.0, 1.0)
    left, right = Command(1.0, 0.5).drives()
    assert right > left                                      # > 0 turns left: longer right strides
    assert Command(1.0, 1.0).drives() == (0.0, 1.5)          # clipped to DRIVE_MAX
    f = DriveFilter(tau_s=0.1)
    assert f.lift_scale == 0.0                               # starts standing
    f.set(1.0, 1.0)
    for _ in range(100):
        f.update(0.01)
    assert f.left == pytest.approx(1.0, abs=1e-3) and f.lift_scale == 1.0
    f.set(0.0, 0.0)
    for _ in range(100):
        f.update(0.01)
    assert f.lift_scale < 0.01                               # stand: the feet stay down
    with pytest.raises(ConfigError, match="turn = 2"):
        Command(1.0, 2.0)


def test_heading_hold_steers_toward_the_target():
    s = Steering(heading_deg=90.0)
    left, right = s.drives(yaw_rad=0.0)
    assert right > left                                      # target to the left: turn left
    left, right = s.drives(yaw_rad=math.pi)
    assert left > right
    assert s.drives(yaw_rad=math.radians(90.0)) == (1.0, 1.0)


def test_command_schedules_parse_and_bad_ones_are_named():
    sched = parse_commands("0:speed=1;4:turn=0.5;8:stop;9:heading=30;10:heading=none,gait=walk")
    assert sched == ((0.0, {"speed": 1.0}), (4.0, {"turn": 0.5}), (8.0, {"speed": 0.0}), (9.0, {"heading": 30.0}),
                     (10.0, {"heading": None, "gait": "walk"}))
    for text, needle in [("4:turn=3", "turn = 3"), ("x:stop", "commands time = 'x'"), ("4:fly=1", "command = 'fly'"),
                         ("5:stop;4:stop", "comes before"), ("4:gait=gallop", "gait = 'gallop'"), ("stop", "no 'T:'"),
                         ("4:stop=1", "stop = '1' takes no value"), ("4:turn=1,heading=5", "turn and heading")]:
        with pytest.raises(ConfigError, match=needle):
            parse_commands(text)
    from scpg.robot.compose import Start

    with pytest.raises(ConfigError, match="turn = 0.5 and heading_deg = 10 are exclusive"):   # the turn was ignored
        Start(turn=0.5, heading_deg=10.0)


def test_the_smooth_lift_leaves_and_meets_the_ground_at_zero_vertical_speed():
    duty, n = 0.65, 70001
    p = np.linspace(0.0, 1.0, n)
    dp = p[1] - p[0]
    z = {profile: leg_trajectory(p, duty, profile)[1] for profile in ("smooth", "sine")}
    speed = {k: np.abs(np.diff(v)) / dp for k, v in z.items()}        # dz per cycle
    swing = 1.0 - duty
    ends = (p[1:] < 0.01 * swing) | ((p[1:] > 0.99 * swing) & (p[1:] <= swing))
    # over the first and last 1 % of the swing the half sine moves at up to pi / swing = 9.0 per cycle,
    # sin^2 at pi sin(2 pi s) / swing: at most 0.56
    assert speed["sine"][ends].max() > 8.5
    assert speed["smooth"][ends].max() < 0.6
    assert z["smooth"].max() == pytest.approx(1.0) and np.mean(z["smooth"] == 0.0) == pytest.approx(duty, abs=1e-3)
    with pytest.raises(ConfigError, match="gait.lift_profile = 'cosine'"):
        GaitParameters(lift_profile="cosine")


def test_leg_ik_puts_the_foot_on_a_flat_stance_line_and_refuses_what_it_cannot_reach():
    from scpg.robot.control.gait import LegIK

    ik = LegIK(0.24, 0.24, 0.42, 0.12, 0.06)
    x = np.linspace(-0.12, 0.12, 25)
    hip, knee = ik.angles(x, np.full_like(x, 0.42))
    # forward kinematics: thigh at `hip` from the vertical (forward positive), shank folded back by `knee`
    foot_x = 0.24 * np.sin(hip) + 0.24 * np.sin(hip - knee)
    foot_depth = 0.24 * np.cos(hip) + 0.24 * np.cos(hip - knee)
    assert np.allclose(foot_x, x, atol=1e-12) and np.allclose(foot_depth, 0.42, atol=1e-12)
    assert np.all(knee > 0.3)                       # always bent: no straight-knee singularity in stance
    # the joint-space sweep of the old mapping, for contrast: a straight leg's foot rises 1.6 cm at +-0.35 rad
    assert 0.48 * (1 - np.cos(0.35)) > 0.015
    with pytest.raises(ConfigError, match="out of reach"):
        LegIK(0.24, 0.24, 0.46, 0.12, 0.06)         # hypot(1.5 x 0.12, 0.46) > 0.48
