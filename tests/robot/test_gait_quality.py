"""Gait quality measured as a roboticist would: duty factor, clearance, slip, timing, cost of transport."""

import math

import numpy as np
import pytest

from scpg.robot.simulation.gait_quality import CONTACT_N, STALL_WINDOW_S, leg_quality, robot_quality


def test_a_leg_with_a_known_step_cycle():
    """0.6 s stance (planted, no slip), 0.4 s swing lifting the foot 3 cm, five cycles at dt = 10 ms."""
    dt, cycle = 0.01, 100
    t = np.arange(5 * cycle)
    phase = t % cycle
    force = np.where(phase < 60, 10.0, 0.0)
    z = np.where(phase < 60, 0.02, 0.02 + 0.03 * np.sin(np.pi * (phase - 60) / 40))
    x = np.zeros(len(t))                 # planted in stance; the swing moves the foot 5 cm forward
    x += 0.05 * np.floor((t + 40) / cycle)
    q = leg_quality(force, np.column_stack([x, np.zeros(len(t)), z]), dt)
    assert q["duty_factor"] == pytest.approx(0.6)
    assert q["clearance_m"] == pytest.approx(0.03, abs=1e-3)
    assert q["stance_s"] == pytest.approx(0.6) and q["swing_s"] == pytest.approx(0.4)
    assert q["steps"] == 4               # the last swing is cut by the window's edge
    assert q["slip_m"] == pytest.approx(0.0, abs=1e-12)


def test_a_chattering_stance_is_one_stance_not_many_zero_height_steps():
    """The known cycle with the foot's force dipping under the contact force for 1-3 samples twice in
    every stance (a planted foot that chatters, as the hexapod's do at slow stepping): still 4 steps
    of 3 cm and a duty factor of 0.6, where an undebounced count gives 12 steps and a 0 cm median."""
    dt, cycle = 0.01, 100
    t = np.arange(5 * cycle)
    phase = t % cycle
    force = np.where(phase < 60, 10.0, 0.0)
    force[(phase >= 15) & (phase < 18)] = 0.1       # 30 ms dip
    force[phase == 40] = 0.0                        # 10 ms dip
    z = np.where(phase < 60, 0.02, 0.02 + 0.03 * np.sin(np.pi * (phase - 60) / 40))
    q = leg_quality(force, np.column_stack([np.zeros(len(t)), np.zeros(len(t)), z]), dt)
    assert q["steps"] == 4 and q["clearance_m"] == pytest.approx(0.03, abs=1e-3)
    assert q["duty_factor"] == pytest.approx(0.6) and q["stance_s"] == pytest.approx(0.6)
    force[(phase >= 15) & (phase < 19)] = 0.1       # 40 ms: MIN_SWING_S, an unloading that counts as a swing
    assert leg_quality(force, np.column_stack([np.zeros(len(t)), np.zeros(len(t)), z]), dt)["steps"] == 9


def test_a_sliding_foot_shows_its_slip():
    dt = 0.01
    n = 200
    force = np.full(n, 5.0)              # always loaded, dragged 1 mm per step
    xyz = np.column_stack([np.arange(n) * 1e-3, np.zeros(n), np.zeros(n)])
    q = leg_quality(force, xyz, dt)
    assert q["duty_factor"] == 1.0 and q["slip_m"] == pytest.approx((n - 1) * 1e-3)
    assert q["clearance_m"] is None and q["steps"] == 0
    assert leg_quality(np.full(n, CONTACT_N * 0.5), xyz, dt)["duty_factor"] == 0.0   # below the contact force


def test_cost_of_transport_heading_and_stall():
    dt, n = 0.01, 1000
    x = np.concatenate([np.linspace(0, 1.0, n // 2), np.full(n // 2, 1.0)])    # 1 m in 5 s, then stops
    yaw = np.linspace(0, math.radians(10), n)
    power = np.full(n, 20.0)
    legs = {"L": {"slip_m": 0.1}, "R": {"slip_m": 0.05}}
    r = robot_quality(x, yaw, power, 2.0, dt, legs)
    assert r["mechanical_energy_j"] == pytest.approx(200.0)
    assert r["cost_of_transport"] == pytest.approx(200.0 / (2.0 * 9.81 * 1.0))
    assert r["heading_drift_deg"] == pytest.approx(10.0)
    # 5 s stopped: the windows straddling the stop see half of it moving on the whole (the slowest 0.05 s before
    # it count as stalled too)
    assert r["stall_time_s"] == pytest.approx(5.0 - STALL_WINDOW_S / 2, abs=0.1)
    assert r["slip_fraction"] == pytest.approx(0.1)     # the worst leg's slip over the 1 m walked
    # a robot that never moves is stalled for all of the span, not the span less one window
    still = robot_quality(np.zeros(n), np.zeros(n), power, 2.0, dt, legs)
    assert still["stall_time_s"] == pytest.approx(n * dt) and still["cost_of_transport"] is None


@pytest.mark.robot
def test_a_walk_reports_its_gait_quality_per_leg():
    """The hexapod's tripod, 4 s: every leg steps, lifts its foot and is loaded in stance."""
    from scpg.robot.simulation.measures import summarize_walk
    from scpg.robot.simulation.run import WalkConfig, walk

    s = summarize_walk(walk(WalkConfig(model="hexapod", duration_s=4.0, seed=1)))
    q = s["gait_quality"]
    assert set(q["legs"]) == {"L1", "R1", "L2", "R2", "L3", "R3"}
    for name, leg in q["legs"].items():
        assert 0.0 < leg["duty_factor"] < 1.0 and leg["steps"] >= 3, (name, leg)
        assert leg["clearance_m"] > 0.0 and leg["slip_m"] >= 0.0
    assert q["cost_of_transport"] > 0 and q["mechanical_energy_j"] > 0
    assert abs(q["heading_drift_deg"]) < 90 and 0.0 <= q["stall_time_s"] <= 4.0


def test_a_circle_walked_is_measured_along_its_path():
    """A body going round a 0.5 m circle at 0.2 m/s for 10 s, swaying 1 cm sideways at 2 Hz: its path is
    2 m (not its +x displacement), along its heading 2 m, turning at 0.4 rad/s; walked backwards, the
    distance along the heading is -2 m."""
    import math

    from scpg.robot.simulation.gait_quality import path_quality

    dt, r, v = 0.01, 0.5, 0.2
    t = np.arange(0, 10.0, dt)
    theta = v / r * t                              # heading: tangent to the circle
    sway = 0.01 * np.sin(2 * np.pi * 2.0 * t)      # sideways, across the heading
    x = r * np.sin(theta) - sway * np.sin(theta)
    y = r * (1 - np.cos(theta)) + sway * np.cos(theta)
    q = path_quality(x, y, theta, dt)
    assert q["path_length_m"] == pytest.approx(v * 10.0, rel=0.02)
    assert q["distance_along_heading_m"] == pytest.approx(v * 10.0, rel=0.02)
    assert q["yaw_rate_deg_s"] == pytest.approx(math.degrees(v / r), rel=0.01)
    assert abs(x[-1] - x[0]) < 0.5 * v * 10.0      # what distance_m would have said: well under the 2 m
    back = path_quality(x, y, theta + np.pi, dt)   # the same path, the body facing the other way
    assert back["distance_along_heading_m"] == pytest.approx(-v * 10.0, rel=0.02)
    assert back["path_length_m"] == pytest.approx(q["path_length_m"])


def test_a_reset_after_a_fall_is_not_walked():
    """The jump back to the start after a fall breaks the path: two 1 m pieces make 2 m, not 3."""
    from scpg.robot.simulation.gait_quality import path_quality

    dt = 0.01
    piece = np.linspace(0.0, 1.0, 500)
    x = np.concatenate([piece, piece])             # put back at 0 after the first metre
    y, yaw = np.zeros_like(x), np.zeros_like(x)
    assert path_quality(x, y, yaw, dt, breaks=(500,))["path_length_m"] == pytest.approx(2.0, rel=0.01)
    assert path_quality(x, y, yaw, dt)["path_length_m"] > 2.5


def test_contact_order_measures_each_legs_lift_off_against_its_offset():
    from scpg.robot.simulation.gait_quality import contact_order

    dt, period = 0.01, 1.0
    t = np.arange(0.0, 10.0, dt)

    def force(lift_off_phase):             # loaded for 60 % of each 1 s cycle, lifting off at this phase
        p = np.mod(t / period - lift_off_phase, 1.0)
        return np.where(p >= 0.4, 10.0, 0.0)

    offsets = np.array([0.0, 0.5, 0.25])
    on_time = np.stack([force(0.0), force(0.5), force(0.25)], axis=1)
    r = contact_order(on_time, offsets, dt)
    assert r["worst"] < 0.011 and r["legs"][0] == 0.0                 # within a sample (0.01 cycle)
    late = np.stack([force(0.0), force(0.58), force(0.25)], axis=1)  # the second leg 0.08 cycle late
    r = contact_order(late, offsets, dt)
    assert r["legs"][1] == pytest.approx(0.08, abs=0.011) and r["worst"] == r["legs"][1]
    early = np.stack([force(0.0), force(0.5), force(0.25 - 0.45)], axis=1)   # 0.45 early: circular, not 0.55
    assert contact_order(early, offsets, dt)["legs"][2] == pytest.approx(0.45, abs=0.011)
    still = np.stack([force(0.0), np.full(t.size, 10.0), force(0.25)], axis=1)   # a leg that never lifts
    assert contact_order(still, offsets, dt)["worst"] is None


def _walked(**config):
    from scpg.robot.simulation.measures import summarize_walk
    from scpg.robot.simulation.run import WalkConfig, walk

    w = walk(WalkConfig(seed=1, **config))
    return w, summarize_walk(w)


@pytest.mark.robot
def test_a_robot_that_stands_is_not_scored_as_walking():
    """``--speed 0``: the CPG runs, the feet stay down. No step frequency, no gait correlation (sway noise is not a
    gait), no cost of transport or slip over a path of millimetres, and stalled for the whole measured span."""
    w, s = _walked(model="quadruped", duration_s=3.0, speed=0.0)
    q = s["gait_quality"]
    assert s["cpg_frequency_hz"] > 5 and all(leg["steps"] == 0 for leg in q["legs"].values())
    assert s["step_frequency_hz"] is None
    assert s["gait"] == {"within_group": None, "across_groups": None}
    assert s["path_cost_of_transport"] is None and s["path_slip_fraction"] is None
    span = len(w.traces["t_s"]) - len(w.traces["t_s"]) // 10
    assert q["stall_time_s"] == pytest.approx(span * w.traces["t_s"][0])


@pytest.mark.robot
def test_a_put_back_after_a_fall_is_neither_slip_nor_gait():
    """A quadruped under 4.88 kg falls twice in 5 s and is put back at the start: the jump is not stance slip (the
    raw feet travel 0.5 m more over it), and the path ratios divide over the samples the gait is measured on."""
    from scpg.robot.simulation.gait_quality import leg_quality, path_quality

    w, s = _walked(model="quadruped", duration_s=5.0, payload_kg=4.88)
    assert s["falls"] >= 1
    start = len(w.traces["t_s"]) // 10
    dt = float(w.traces["t_s"][0])
    force, feet = w.traces["foot_force_n"][start:], w.traces["foot_xyz_m"][start:]
    raw = max(leg_quality(force[:, i], feet[:, i], dt)["slip_m"] for i in range(force.shape[1]))
    q = s["gait_quality"]
    worst = max(leg["slip_m"] for leg in q["legs"].values())
    assert raw > worst + 0.3 and worst < 0.5            # measured: 0.94 m raw, 0.36 m walked
    breaks = tuple(k + 1 - start for k in w.fall_steps if k + 1 > start)
    length = path_quality(w.traces["x_m"][start:], w.traces["y_m"][start:], w.traces["yaw_rad"][start:], dt,
                          breaks)["path_length_m"]
    assert s["path_cost_of_transport"] == pytest.approx(q["mechanical_energy_j"] / (w.mass_kg * 9.81 * length))
    assert s["path_slip_fraction"] == pytest.approx(worst / length)


@pytest.mark.robot
def test_open_loop_still_reads_the_sensor_and_a_clamp_gives_ref_nothing():
    """At a fixed voltage the FSR is read but not used: the reading is the feet's (the trace's voltage is the fixed
    one). While the lock-up guard clamps Ref, Ref's rate is 0 in the trace, not the mapped rate."""
    w, s = _walked(model="quadruped", duration_s=2.0, open_loop_voltage_v=2.0)
    assert s["mean_fsr_voltage_v"] > 0.5 and set(np.round(w.traces["voltage_v"], 9)) == {2.0}
    from scpg.robot.simulation.measures import summarize_walk
    from scpg.robot.simulation.run import WalkConfig, walk

    w = walk(WalkConfig(model="quadruped", duration_s=5.0, seed=26, open_loop_voltage_v=5.0, preset="paper-v1",
                        lock_guard="clamp"))
    s = summarize_walk(w)
    assert any("clamp" in e["action"] for e in s["lockups"])
    rate = w.traces["ref_rate_hz"]
    assert rate.max() == pytest.approx(171.0, abs=1.0) and (rate == 0.0).any()   # measured: 133 Hz on the mean
    assert s["mean_ref_rate_hz"] < 160


def test_every_body_on_the_floor_has_a_name_of_its_own():
    """The hexapod's lower legs are unnamed in its MJCF: they are named by their parent, so that a fall's report
    says which legs rest on the floor."""
    from scpg.robot.simulation.env import make_robot_env
    from scpg.robot.simulation.run import GroundRecorder

    env = make_robot_env("hexapod")
    env.reset(seed=1)
    bodies = GroundRecorder(1, env).bodies
    assert None not in bodies and len(set(bodies)) == len(bodies) and "L1/0" in bodies
