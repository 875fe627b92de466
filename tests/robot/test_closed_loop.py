"""Closed loop in MuJoCo, per robot: the legs alternate in their groups, the body walks forward,
more load on the feet raises the CPG frequency (and open loop does not), and the Gymnasium API."""

import numpy as np
import pytest

from scpg.robot.compose import ControllerConfig
from scpg.robot.simulation.env import make_robot_env
from scpg.robot.simulation.measures import gait_correlations, summarize_walk
from scpg.robot.simulation.run import WalkConfig, walk

pytestmark = pytest.mark.robot


@pytest.mark.parametrize("model, min_speed", [("quadruped", 0.25), ("hexapod", 0.1), ("biped", 0.25)])
def test_each_robot_walks_forward_in_its_gait(model, min_speed):
    w = walk(WalkConfig(model=model, duration_s=6.0, seed=2))
    s = summarize_walk(w)
    # Measured at seed 2: quadruped 0.50, hexapod 0.23, biped 0.58 m/s; the bounds are about half.
    assert s["falls"] == 0
    assert s["mean_speed_m_s"] > min_speed
    assert abs(s["lateral_drift_m"]) < s["distance_m"]       # forward, not sideways
    # a straight walk's path is its x distance (within the sway and drift) and it barely turns
    assert s["distance_m"] <= s["path_length_m"] < 1.15 * s["distance_m"]
    assert s["distance_along_heading_m"] > 0.9 * s["distance_m"] and abs(s["yaw_rate_deg_s"]) < 3.0
    g = gait_correlations(w)
    assert g["across_groups"] < -0.2                  # the two groups alternate (measured -0.34, feet down 65 %)
    if model != "biped":                               # (a biped has one leg per group)
        assert g["within_group"] > 0.5                 # the legs of a group lift together
    assert s["alternation"] > 0.8 and 8.0 < s["cpg_frequency_hz"] < 18.0


def test_payload_raises_the_cpg_frequency_in_closed_loop_only():
    def freq(payload, open_loop=None):
        s = summarize_walk(walk(WalkConfig("quadruped", 12.0, seed=1, payload_kg=payload,
                                           open_loop_voltage_v=open_loop)))
        return s["cpg_frequency_hz"], s["mean_total_foot_force_n"], s["mean_voltage_v"]

    f0, force0, v0 = freq(0.0)
    f4, force4, v4 = freq(2.4)   # about one body mass: what its Solo-class knees (2.7 N m) carry without a fall
    assert force4 > 1.8 * force0              # 2.44 kg robot + 2.4 kg (x 1.98): the feet feel it (measured x 1.94)
    assert v4 > 1.25 * v0                     # measured 1.31 -> 1.76 V (paper-v3's gait: 1.30 -> 1.87 V)
    # Measured 11.62 -> 11.76 Hz (paper-v3: 11.47 -> 11.76); the network runs 8 s of its time here (time scale 1.65: 7.3 s), so one
    # burst more is under 0.14 Hz: the rise must be at least one burst.
    assert f4 >= f0 + 0.125
    o0, _, _ = freq(0.0, open_loop=0.75)
    o4, _, _ = freq(2.4, open_loop=0.75)
    assert o0 == o4                           # the open-loop network never sees the feet


@pytest.mark.parametrize("model", ["quadruped", "hexapod", "biped"])
def test_wrapper_passes_gymnasiums_environment_checker(model):
    from gymnasium.utils.env_checker import check_env

    check_env(make_robot_env(model, controller=ControllerConfig(seed=1)), skip_render_check=True)   # spaces, seeding, determinism, API


def test_gymnasium_interface_and_residual_action():
    env = make_robot_env("hexapod", controller=ControllerConfig(seed=1))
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
    a = make_robot_env("biped", controller=ControllerConfig(seed=4))
    b = make_robot_env("biped", controller=ControllerConfig(seed=4))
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
    a, b = make_robot_env(model, controller=ControllerConfig(seed=2)), make_robot_env(model, controller=ControllerConfig(seed=2))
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
    import mujoco

    from scpg.robot.simulation.models import make_base_env, nominal_foot_force_n, robot_spec

    env = make_base_env("quadruped", payload_kg=2.0, friction=0.3, slope_deg=10.0).unwrapped
    m = env.model
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    assert m.geom_friction[floor, 0] == 0.3 and m.geom_priority[floor] > max(np.delete(m.geom_priority, floor))
    assert np.sum(m.body_mass) == pytest.approx(env.scpg_unloaded_mass_kg + 2.0)
    assert np.degrees(np.arctan2(-m.opt.gravity[0], -m.opt.gravity[2])) == pytest.approx(10.0)
    # The FSR is sized for the robot, not for its payload: weight over the two stance feet of a trot.
    assert nominal_foot_force_n(env, robot_spec("quadruped")) == pytest.approx(env.scpg_unloaded_mass_kg * 9.81 / 2)
    # Slippery floor: the same gait's feet slide more (measured: the worst foot slides 0.12 m in 4 s on
    # the dry floor, 0.27 m at friction 0.05).
    def slide_m(friction):
        legs = summarize_walk(walk(WalkConfig("quadruped", 4.0, seed=1, friction=friction)))["gait_quality"]["legs"]
        return max(leg["slip_m"] for leg in legs.values())

    assert slide_m(0.05) > 1.8 * slide_m(None)


def test_rough_floor_is_a_seeded_height_field_of_the_stated_rms():
    from scpg.robot.simulation.models import make_base_env

    def heights(seed):
        m = make_base_env("hexapod", roughness_m=0.01, terrain_seed=seed).unwrapped.model
        assert m.nhfield == 1
        return m.hfield_data * m.hfield_size[0, 2] - 3 * 0.01      # metres about z = 0

    z = heights(1)
    assert np.std(z) == pytest.approx(0.01, rel=0.05) and abs(np.mean(z)) < 1e-3
    assert np.array_equal(z, heights(1)) and not np.array_equal(z, heights(2))
    # The robot stands on it: the biped's feet touch down at heights that spread 1.6 mm on the flat
    # and 16.6 mm on 2 cm RMS (6 s, seed 1; the rest is the foot's sink into the contact).
    def touchdown_spread_m(roughness_m):
        from scpg.robot.simulation.gait_quality import CONTACT_N, debounced_stance

        tr = walk(WalkConfig("biped", 6.0, seed=1, roughness_m=roughness_m)).traces
        heights = []
        for i in range(tr["foot_force_n"].shape[1]):
            stance = debounced_stance(tr["foot_force_n"][:, i] > CONTACT_N, float(tr["t_s"][0]))
            heights += list(tr["foot_xyz_m"][1:, i, 2][stance[1:] & ~stance[:-1]])
        return float(np.std(heights))

    assert touchdown_spread_m(0.0) < 0.004 and touchdown_spread_m(0.02) > 0.01
