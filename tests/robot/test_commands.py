"""Commanding a walk: turning both ways, stopping, holding a heading, switching gait mid-walk, the command action."""

import numpy as np
import pytest

from scpg.robot.compose import ControllerConfig
from scpg.robot.config import WalkConfig
from scpg.robot.simulation.env import make_robot_env
from scpg.robot.simulation.run import walk
from scpg.robot.specs import ROBOTS

DT = 0.01   # control period of every robot, s


def yaw_change_deg(w, start_s=0.0):
    yaw = np.degrees(np.unwrap(w.traces["yaw_rad"]))
    return float(yaw[-1] - yaw[int(start_s / DT)])


@pytest.mark.parametrize("model,mapping,bound", [("hexapod", None, 100.0), ("quadruped", None, 150.0),
                                                 ("ant", None, 40.0), ("ant", "phase", 120.0)])
def test_the_robot_turns_both_ways_on_command(model, mapping, bound):
    # Measured over 6 s, seed 1: straight 3 deg (hexapod), 0.1 deg (quadruped), 9 deg (Ant, drive mapping),
    # 0.5 deg (Ant, phase) of drift; turn +-0.6: +163/-162, +384/-391 (the quadruped's abduction joints sweep
    # its feet across the body), +98/-81 and +200/-205 deg. Each bound is over twice the straight walk's
    # drift and under two thirds of the smaller measured turn.
    left = yaw_change_deg(walk(WalkConfig(model=model, duration_s=6.0, seed=1, turn=0.6, mapping=mapping)))
    right = yaw_change_deg(walk(WalkConfig(model=model, duration_s=6.0, seed=1, turn=-0.6, mapping=mapping)))
    assert left > bound and right < -bound


def test_the_quadruped_turns_at_full_command_without_rolling_or_slipping():
    from scpg.robot.simulation.measures import summarize_walk

    s = summarize_walk(walk(WalkConfig(model="quadruped", duration_s=10.0, seed=61, turn=1.0)))
    # measured (seed 61): 101 deg/s, roll 1.4 deg (95th percentile), the worst leg slipping 11 % of the path
    assert s["yaw_rate_deg_s"] >= 20.0 and s["roll_p95_deg"] < 5.0 and s["path_slip_fraction"] < 0.15
    assert s["falls"] == 0 and s["path_length_m"] > 2.0               # a walked circle, not a spin in place


def test_stop_brings_the_robot_to_a_standstill_on_its_feet():
    w = walk(WalkConfig(model="hexapod", duration_s=6.0, seed=1, commands="3:stop"))
    tr = w.traces
    late = slice(int(4.5 / DT), None)              # 1.5 s after the command: the drive has decayed (tau 0.3 s)
    walked = tr["x_m"][int(3.0 / DT)]
    assert walked > 0.4                            # it walked before (measured 0.46 m in 3 s, at time scale 3.25)
    assert abs(tr["x_m"][-1] - tr["x_m"][int(4.5 / DT)]) < 0.01          # then stands: < 1 cm in 1.5 s
    assert np.ptp(tr["lift_q_rad"][late], axis=0).max() < 0.03           # legs still (measured 0.012 rad)
    assert np.all(tr["foot_force_n"][late] > 0.5)                        # every foot loaded, all the time
    assert w.falls == 0


def test_a_held_heading_is_reached_and_kept():
    free = walk(WalkConfig(model="hexapod", duration_s=6.0, seed=1))
    left = walk(WalkConfig(model="hexapod", duration_s=6.0, seed=1, heading_deg=30.0))
    right = walk(WalkConfig(model="hexapod", duration_s=6.0, seed=1, heading_deg=-30.0))
    assert abs(yaw_change_deg(free)) < 10.0                     # measured 3 deg of drift
    assert abs(yaw_change_deg(left, 3.0)) < 5.0                 # turned in the first 3 s, then held
    assert yaw_change_deg(left) == pytest.approx(30.0, abs=5.0)   # measured 30.2 and -29.7 deg
    assert yaw_change_deg(right) == pytest.approx(-30.0, abs=5.0)
    assert left.distance_m > 0.6 * free.distance_m              # measured 1.13 m against 1.33 m


@pytest.mark.parametrize("model,to", [("quadruped", "walk")])
def test_gait_switches_mid_walk_without_a_fall_and_the_legs_follow(model, to):
    w = walk(WalkConfig(model=model, duration_s=6.0, seed=1, commands=f"2:gait={to}", mapping="phase"))
    assert w.falls == 0 and w.distance_m > 0.3
    assert [g for _, g in w.gaits] == [w.config.gait or ("trot" if model == "quadruped" else "tripod"), to]
    # After the switch the lift joints follow the new offsets: in a walk/wave no two legs lift together,
    # so the strongest pairwise correlation of the (signed) lift angles falls: measured 1.0 before
    # (trot/tripod pairs), -0.03 (walk) and 0.22 (wave) after.
    sign = np.array([leg.lift_direction for leg in ROBOTS[model].legs])

    def max_pair_corr(a, b):
        c = np.corrcoef((w.traces["lift_q_rad"][int(a / DT):int(b / DT)] * sign).T)
        return np.max(c[np.triu_indices_from(c, 1)])
    assert max_pair_corr(1.0, 2.0) > 0.95
    assert max_pair_corr(4.0, 6.0) < 0.8


def test_command_action_space_drives_the_sides():
    from gymnasium.utils.env_checker import check_env

    env = make_robot_env("hexapod", controller=ControllerConfig(seed=1), action="command")
    check_env(env, skip_render_check=True)
    assert env.action_space.shape == (2,)
    env.reset(seed=0)
    yaw = [env.body_yaw()]
    for _ in range(300):
        env.step(np.array([0.2, 1.2]))             # right strides longer: turn left
        yaw.append(env.body_yaw())
    assert np.unwrap(yaw)[-1] - yaw[0] > 0.7       # measured 0.91 rad in 3 s (hexapod at time scale 3.25)
    assert env.controller.drive.right > env.controller.drive.left


def test_bad_commands_are_refused_before_the_walk():
    from scpg.errors import ConfigError

    with pytest.raises(ConfigError, match="gait \\(of the hexapod\\) = 'trot'"):
        WalkConfig(model="hexapod", gait="trot")
    with pytest.raises(ConfigError, match="commands gait \\(of the biped\\) = 'wave'"):
        WalkConfig(model="biped", commands="1:gait=wave")
    with pytest.raises(ConfigError, match="speed = 3"):
        WalkConfig(speed=3.0)
    with pytest.raises(ConfigError, match="needs mapping = 'phase'"):   # the Ant's default is drive
        WalkConfig(model="ant", commands="2:gait=walk")
