"""MuJoCo's step as an option (``--physics-step-ms``, ``--integrator``): the control period stays the robot's,
the servo law or the torque line runs at every physics step of the new length, the default is untouched, and
bad values name the field, the value and what is allowed."""

import mujoco
import numpy as np
import pytest

from scpg.errors import ConfigError
from scpg.robot.compose import ControllerConfig, Physics
from scpg.robot.config import WalkConfig
from scpg.robot.simulation import env as env_module
from scpg.robot.simulation.env import make_robot_env
from scpg.robot.simulation.run import walk
from scpg.robot.specs import robot_spec

pytestmark = pytest.mark.robot


def built(model: str, physics: Physics = Physics()):
    env = make_robot_env(model, controller=ControllerConfig(seed=1), physics=physics)
    return env, env.unwrapped.model


@pytest.mark.parametrize("model,step_ms,integrator,skip", [("quadruped", 5.0, None, 2), ("biped", 10.0, "euler", 1),
                                                          ("phantomx", 1.0, "rk4", 4)])
def test_the_step_and_integrator_are_mujocos_and_the_control_period_stays(model, step_ms, integrator, skip,
                                                                          monkeypatch):
    spec = robot_spec(model)
    env, m = built(model, Physics(step_ms=step_ms, integrator=integrator))
    assert m.opt.timestep == pytest.approx(step_ms / 1e3, rel=1e-12) and env.unwrapped.frame_skip == skip
    assert env.dt == pytest.approx(spec.control_dt_s, rel=1e-12)
    expected = getattr(mujoco.mjtIntegrator, "mjINT_" + (integrator or "implicitfast").upper())
    assert m.opt.integrator == expected
    env._compiled_physics = None     # the Python physics loop, seen step by step (the compiled one: its numbers)
    steps, real = [], env_module.mujoco.mj_step

    def counted(mm, dd, *a):
        steps.append(float(dd.time))
        real(mm, dd, *a)

    monkeypatch.setattr(env_module.mujoco, "mj_step", counted)
    env.reset(seed=1)
    for _ in range(5):
        env.advance()
    assert len(steps) == 5 * skip                       # the law's physics steps, each of the new length
    assert np.allclose(np.diff(steps), step_ms / 1e3)


def test_the_default_is_the_robots_own_and_naming_it_changes_nothing():
    spec = robot_spec("hexapod")
    env, m = built("hexapod")
    assert m.opt.timestep == spec.timestep_s and env.unwrapped.frame_skip == spec.frame_skip
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    a = walk(WalkConfig(model="hexapod", duration_s=1.0, seed=3, video=False))
    b = walk(WalkConfig(model="hexapod", duration_s=1.0, seed=3, video=False, physics_step_ms=2.0,
                        integrator="implicitfast"))
    for key in ("x_m", "y_m", "z_m", "foot_force_n"):
        assert np.array_equal(a.traces[key], b.traces[key]), key        # bit for bit


def test_a_5_ms_step_walks_the_quadruped_to_its_targets_on_an_unseen_seed():
    """5 ms with implicitfast (many MuJoCo locomotion models' step): benchmarks/results/physics.md has every
    robot and setting on seeds 61-63; the quadruped meets every gait target there with the same speed within 4 %."""
    from scpg.robot.studies.targets import walk_quality

    r = walk_quality("quadruped", 62, physics_step_ms=5.0)
    base = walk_quality("quadruped", 62)
    assert r["meets_targets"] and r["walks_as_offered"], r
    assert r["speed_m_s"] == pytest.approx(base["speed_m_s"], rel=0.06)


@pytest.mark.parametrize("kwargs,message", [
    ({"physics_step_ms": 3.0}, "physics_step_ms = 3 ms does not divide the quadruped's control period of 10 ms; "
                               "allowed: the period over a whole number, e.g. 10, 5, 2.5, 2"),
    ({"physics_step_ms": 0.01}, "physics_step_ms = 0.01"),
    ({"physics_step_ms": float("nan")}, "physics_step_ms"),
    ({"integrator": "verlet"}, "integrator = 'verlet' is not allowed; allowed: 'euler', 'rk4', 'implicit', "
                               "'implicitfast'"),
    ({"model": "phantomx", "physics_step_ms": 5.0}, "the phantomx's control period of 4 ms"),
])
def test_bad_physics_settings_name_the_field_and_what_is_allowed(kwargs, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        WalkConfig(**kwargs)


def test_the_gymnasium_environment_takes_the_physics_step():
    import gymnasium as gym

    env = gym.make("scpg/Quadruped-sCPG-v0", physics=Physics(step_ms=5.0, integrator="euler"))
    base = env.unwrapped.loop.unwrapped
    assert base.model.opt.timestep == 0.005 and base.frame_skip == 2
    assert base.model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    env.close()
