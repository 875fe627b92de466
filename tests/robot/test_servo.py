"""The joint servo: PD with feedforward of the gait's velocity and acceleration, and load acceptance in early stance."""

from dataclasses import replace

import numpy as np
import pytest

from scpg.errors import ConfigError
from scpg.robot.compose import ControllerConfig
from scpg.robot.simulation.env import SCPGWrapper
from scpg.robot.simulation.models import make_base_env
from scpg.robot.specs import robot_spec

pytestmark = pytest.mark.robot


def tracking_error_rad(spec, steps=300):
    """RMS of (measured - commanded) lift-joint angle over a walk, each sample against the targets sent."""
    env = SCPGWrapper(make_base_env(spec.name), spec, ControllerConfig(seed=1))
    env.reset(seed=1)
    env.controller.warm_up()
    err = []
    for _ in range(steps):
        env.advance()
        err.append(env.joint_angles()[1::2] - env.targets[1::2])
    return float(np.sqrt(np.mean(np.square(err[50:]))))


@pytest.mark.parametrize("model", ["hexapod", "quadruped"])
def test_feedforward_makes_the_joints_follow_the_gait(model):
    spec = robot_spec(model)
    assert spec.feedforward != (0.0, 0.0)
    ideal = replace(spec, actuators=None)         # what the feedforward does, with torque to spare
    with_ff = tracking_error_rad(ideal)
    without = tracking_error_rad(replace(ideal, feedforward=(0.0, 0.0), load_acceptance=None))
    # measured: hexapod 0.049 against 0.095 rad, quadruped 0.086 against 0.131 rad
    assert with_ff < 0.8 * without
    # within the real actuators' limits it still helps, less where the torque saturates (measured: quadruped
    # 0.127 against 0.144 rad)
    assert tracking_error_rad(spec) < 0.95 * tracking_error_rad(replace(spec, feedforward=(0.0, 0.0),
                                                                        load_acceptance=None))


def test_load_acceptance_ramps_the_lift_gains_over_early_stance():
    spec = replace(robot_spec("hexapod"), feedforward=(0.0, 0.0), load_acceptance=(0.2, 0.4))
    env = SCPGWrapper(make_base_env("hexapod"), spec, ControllerConfig(seed=1))
    env.reset(seed=1)
    c, data = env.controller, env.unwrapped.data
    duty = c.duty_factor
    # legs at: mid-swing, touch-down, 20 % and 40 % into stance, late stance, and lift-off
    c.leg_phase = np.array([0.5 * (1 - duty), 1 - duty, 1 - duty + 0.2 * duty, 1 - duty + 0.4 * duty, 0.95, 0.0])
    data.qvel[env._vadr] = 0.0
    targets = data.qpos[env._qadr] + 0.1                      # 0.1 rad short on every joint, at rest
    torque = env.pd_control(targets)[env._act] * env._gear
    assert np.allclose(torque[0::2], spec.kp * 0.1)          # the hips keep their gain
    assert np.allclose(torque[1::2] / (spec.kp * 0.1), [1.0, 0.2, 0.6, 1.0, 1.0, 1.0])


def test_the_torque_speed_line():
    from scpg.robot.specs import AX_12A, ActuatorLimits

    a = ActuatorLimits(2.0, 10.0, "test")
    low, high = a.torque_range_nm(np.array([0.0, 5.0, -5.0, 12.0, -12.0]))
    assert np.allclose(high, [2.0, 1.0, 2.0, 0.0, 2.0])     # driving forward loses torque with speed; braking keeps it
    assert np.allclose(low, [-2.0, -2.0, -1.0, -2.0, 0.0])
    # exactly the numbers of a branch per sign (the walks' torques are bit for bit those of that form)
    w = np.concatenate([np.linspace(-15.0, 15.0, 3001), [0.0, -0.0, 1e-300, -1e-300, 10.0, -10.0, 1e9, -1e9]])
    low, high = a.torque_range_nm(w)
    assert np.array_equal(high, np.where(w > 0.0, 2.0 * np.maximum(0.0, 1.0 - w / 10.0), 2.0))
    assert np.array_equal(low, np.where(w < 0.0, -2.0 * np.maximum(0.0, 1.0 + w / 10.0), -2.0))
    assert AX_12A.stall_torque_nm == 1.5 and AX_12A.no_load_speed_rad_s == pytest.approx(6.178, abs=1e-3)
    with pytest.raises(ConfigError, match="actuators.stall_torque_nm"):
        ActuatorLimits(0.0, 1.0, "none")


@pytest.mark.parametrize("model", ["quadruped", "hexapod", "biped"])
def test_walks_stay_within_their_actuators_limits(model):
    spec = robot_spec(model)
    env = SCPGWrapper(make_base_env(model), spec, ControllerConfig(seed=1))
    env.reset(seed=1)
    data, worst = env.unwrapped.data, 0.0
    saturated = 0
    for _ in range(300):
        low, high = spec.actuators.torque_range_nm(data.qvel[env._vadr])   # at the speed the command is made at
        env.step()
        tau = data.qfrc_actuator[env._vadr]          # a motor's force is gear x its command, all the step long
        worst = max(worst, float(np.max(np.maximum(tau - high, low - tau))))
        saturated += int(np.any(np.isclose(tau, high) | np.isclose(tau, low)))
    assert worst <= 1e-9
    assert saturated > 0                             # the limits are met, not idle (the gaits reach them)


def _servo_inputs(rng, n_legs, n_joints, nu, accept, feedforward, limits, first):
    """Random arguments of the servo (joint values around a walk's, every branch by the flags)."""
    f_v, f_i = (0.45, 0.75) if feedforward else (0.0, 0.0)
    n_q = n_joints + 7                                               # a free body's 7 coordinates first
    index = lambda: 7 + rng.permutation(n_joints).astype(np.int64)   # noqa: E731 - scattered joint addresses
    return [rng.normal(0, 0.5, n_joints), rng.normal(0, 0.5, n_q), rng.normal(0, 8.0, n_q), rng.uniform(1e-4, 1e-2, 40),
            index(), index(), rng.permutation(40)[:n_joints].astype(np.int64), rng.uniform(1, 20, n_joints),
            rng.uniform(0.01, 0.5, n_joints), rng.uniform(0, 1, n_legs), 0.6, *((0.2, 0.4) if accept else (1.0, 0.0)),
            rng.normal(0, 0.5, n_joints), rng.normal(0, 5.0, n_joints), int(first), 0.01, f_v, f_i,
            *((1.5, 6.18) if limits else (0.0, 1.0)), rng.permutation(nu)[:n_joints].astype(np.int64),
            rng.uniform(0.5, 2, n_joints), rng.uniform(-3, -0.5, n_joints), rng.uniform(0.5, 3, n_joints), np.empty(nu)]


@pytest.mark.parametrize("accept", [True, False])
@pytest.mark.parametrize("feedforward", [True, False])
@pytest.mark.parametrize("limits", [True, False])
def test_the_compiled_servo_gives_the_numpy_servos_numbers_exactly(accept, feedforward, limits):
    from scpg.jit import compiled
    from scpg.robot.simulation.env import pd_commands_numpy

    pd = compiled("scpg.robot.control.servo_jit", "pd_commands")
    rng = np.random.default_rng(7)
    held = 0
    for n_legs, n_joints, nu in ((4, 8, 8), (6, 12, 14), (4, 12, 12), (0, 6, 6)):
        for k in range(20):
            args = _servo_inputs(rng, n_legs, n_joints, nu, accept, feedforward, limits, first=k % 4 == 0)
            copied = lambda: [a.copy() if isinstance(a, np.ndarray) else a for a in args]   # noqa: E731
            numpy_args, unlimited = copied(), copied()
            pd(*args)
            pd_commands_numpy(*numpy_args)
            assert np.array_equal(args[-1], numpy_args[-1])            # the commands, bit for bit
            assert np.array_equal(args[13], numpy_args[13]) and np.array_equal(args[14], numpy_args[14])  # the state
            unlimited[19] = 0.0
            pd_commands_numpy(*unlimited)
            held += not np.array_equal(unlimited[-1], args[-1])
    assert (held > 0) == limits                                        # the torque line is met, not idle


@pytest.mark.parametrize("model", ["quadruped", "hexapod", "biped"])
def test_a_walk_on_the_compiled_servo_is_the_numpy_servos_walk(model):
    from scpg.robot.simulation.env import pd_commands_numpy

    def walked(numpy_servo):
        env = SCPGWrapper(make_base_env(model), robot_spec(model), ControllerConfig(seed=2))
        if numpy_servo:
            env._pd = pd_commands_numpy
        env.reset(seed=2)
        q = []
        for _ in range(200):
            env.advance()
            q.append(env.joint_angles())
        return np.array(q)

    compiled_walk = walked(False)
    assert np.ptp(compiled_walk[100:], axis=0).max() > 0.2       # it walks: the joints swing
    assert np.array_equal(compiled_walk, walked(True))
