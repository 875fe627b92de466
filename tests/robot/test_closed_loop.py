"""Closed loop in MuJoCo, per robot: the legs alternate in their groups, the body walks forward,
more load on the feet raises the CPG frequency (and open loop does not), and the Gymnasium API."""

import numpy as np
import pytest

from scpg.robot.env import make_robot_env
from scpg.robot.run import WalkConfig, gait_correlations, summarize_walk, walk

pytestmark = pytest.mark.robot


@pytest.mark.parametrize("model, min_speed", [("quadruped", 0.1), ("hexapod", 0.08), ("biped", 0.2)])
def test_each_robot_walks_forward_in_its_gait(model, min_speed):
    w = walk(WalkConfig(model=model, duration_s=6.0, seed=2))
    s = summarize_walk(w)
    # Measured at seed 2: quadruped 0.24, hexapod 0.26, biped 0.61 m/s; the bounds are about half or less.
    assert s["falls"] == 0
    assert s["mean_speed_m_s"] > min_speed
    assert abs(s["lateral_drift_m"]) < s["distance_m"]       # forward, not sideways
    g = gait_correlations(w)
    assert g["across_groups"] < -0.2                  # the two groups alternate
    if model != "biped":                               # (a biped has one leg per group)
        assert g["within_group"] > 0.5                 # the legs of a group lift together
    assert s["alternation"] > 0.8 and 8.0 < s["cpg_frequency_hz"] < 18.0


def test_payload_raises_the_cpg_frequency_in_closed_loop_only():
    def freq(payload, open_loop=None):
        s = summarize_walk(walk(WalkConfig("quadruped", 12.0, seed=1, payload_kg=payload,
                                           open_loop_voltage_v=open_loop)))
        return s["cpg_frequency_hz"], s["mean_total_foot_force_n"], s["mean_voltage_v"]

    f0, force0, v0 = freq(0.0)
    f4, force4, v4 = freq(4.0)
    assert force4 > 3 * force0                # 0.9 kg robot + 4 kg: the feet feel it
    assert v4 > 1.8 * v0                      # measured 0.46 -> 1.03 V (seeds 1-3: 0.44-0.46 -> 1.02-1.05 V)
    # Measured 9.82 -> 10.18 Hz; seeds 1-3 rise by 0.18-0.36 Hz, i.e. one to two bursts in the 5.7 s of
    # network time measured (the resolution is 0.175 Hz): the rise must be at least one burst.
    assert f4 >= f0 + 0.17
    o0, _, _ = freq(0.0, open_loop=0.75)
    o4, _, _ = freq(4.0, open_loop=0.75)
    assert o0 == o4                           # the open-loop network never sees the feet


@pytest.mark.parametrize("model", ["quadruped", "hexapod", "biped"])
def test_wrapper_passes_gymnasiums_environment_checker(model):
    from gymnasium.utils.env_checker import check_env

    check_env(make_robot_env(model, seed=1), skip_render_check=True)   # spaces, seeding, determinism, API


def test_gymnasium_interface_and_residual_action():
    env = make_robot_env("hexapod", seed=1)
    obs, info = env.reset(seed=3)
    assert obs.shape == env.observation_space.shape
    assert env.action_space.shape == (12,)
    out = env.step(None)
    assert len(out) == 5
    obs, reward, terminated, truncated, info = out
    assert obs.shape == env.observation_space.shape and isinstance(reward, float)
    assert set(info["scpg"]) >= {"voltage_v", "ref_rate_hz", "phase_rad", "cpg_frequency_hz", "foot_forces_n"}
    base_targets = env.targets.copy()
    env.step(np.full(12, 0.1))
    assert np.allclose(env.targets - 0.1, env.controller._targets)
    # Same seeds, same trajectory.
    a = make_robot_env("biped", seed=4)
    b = make_robot_env("biped", seed=4)
    a.reset(seed=0)
    b.reset(seed=0)
    for _ in range(100):
        oa = a.step(None)[0]
        ob = b.step(None)[0]
    assert np.array_equal(oa, ob)
    assert base_targets.shape == (12,)


@pytest.mark.parametrize("model", ["quadruped", "biped"])
def test_the_runners_advance_is_step_without_the_gymnasium_outputs(model):
    # scpg robot steps with advance(): the same physics and controller as step(), bit for bit
    a, b = make_robot_env(model, seed=2), make_robot_env(model, seed=2)
    a.reset(seed=5)
    b.reset(seed=5)
    for _ in range(150):
        fallen_a = a.step(None)[4]["scpg"]["fallen"]
        fallen_b = b.advance()
        assert fallen_a == fallen_b
    assert np.array_equal(a.unwrapped.data.qpos, b.unwrapped.data.qpos)
    assert np.array_equal(a.controller._targets, b.controller._targets)
    assert a.controller.state() == b.controller.state()


def test_conditions_reach_the_physics():
    from scpg.robot.models import make_base_env, nominal_foot_force_n, robot_spec
    import mujoco

    env = make_base_env("quadruped", payload_kg=2.0, friction=0.3, slope_deg=10.0).unwrapped
    m = env.model
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    assert m.geom_friction[floor, 0] == 0.3 and m.geom_priority[floor] > max(np.delete(m.geom_priority, floor))
    assert np.sum(m.body_mass) == pytest.approx(env.scpg_unloaded_mass_kg + 2.0)
    assert np.degrees(np.arctan2(-m.opt.gravity[0], -m.opt.gravity[2])) == pytest.approx(10.0)
    # The FSR is sized for the robot, not for its payload: weight over the two stance feet of a trot.
    assert nominal_foot_force_n(env, robot_spec("quadruped")) == pytest.approx(env.scpg_unloaded_mass_kg * 9.81 / 2)
    # Slippery floor: the same gait ends somewhere else (measured: dry 0.83 m forward, 0.17 m to the side;
    # at friction 0.05, 0.87 m and 0.03 m: 15 cm apart).
    dry = summarize_walk(walk(WalkConfig("quadruped", 4.0, seed=1)))
    icy = summarize_walk(walk(WalkConfig("quadruped", 4.0, seed=1, friction=0.05)))
    apart = np.hypot(icy["distance_m"] - dry["distance_m"], icy["lateral_drift_m"] - dry["lateral_drift_m"])
    assert apart > 0.1


def test_rough_floor_is_a_seeded_height_field_of_the_stated_rms():
    from scpg.robot.models import make_base_env

    def heights(seed):
        m = make_base_env("hexapod", roughness_m=0.01, terrain_seed=seed).unwrapped.model
        assert m.nhfield == 1
        return m.hfield_data * m.hfield_size[0, 2] - 3 * 0.01      # metres about z = 0

    z = heights(1)
    assert np.std(z) == pytest.approx(0.01, rel=0.05) and abs(np.mean(z)) < 1e-3
    assert np.array_equal(z, heights(1)) and not np.array_equal(z, heights(2))
    # The robot feels it: the biped walks 0.60 m/s on the flat and 0.11 m/s on 2 cm RMS (6 s, seed 1).
    flat = summarize_walk(walk(WalkConfig("biped", 6.0, seed=1)))
    rough = summarize_walk(walk(WalkConfig("biped", 6.0, seed=1, roughness_m=0.02)))
    assert rough["mean_speed_m_s"] < 0.5 * flat["mean_speed_m_s"]
