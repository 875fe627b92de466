"""The joint servo: PD with feedforward of the gait's velocity and acceleration, and load acceptance in early stance."""

from dataclasses import replace

import numpy as np
import pytest

from scpg.errors import ConfigError
from scpg.robot.compose import ControllerConfig
from scpg.robot.simulation.env import SCPGWrapper, make_robot_env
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


def physics_steps(model: str, steps: int, monkeypatch, seed: int = 1):
    """Walk ``steps`` control steps and record, before every physics step, each driven joint's speed (rad/s) and
    the torque its motor gives in that step (N m: gear x command, as MuJoCo applies it)."""
    import scpg.robot.simulation.env as env_module

    spec = robot_spec(model)
    env = SCPGWrapper(make_base_env(model), spec, ControllerConfig(seed=seed))
    env.reset(seed=seed)
    env._compiled_physics = None     # the Python physics loop, seen step by step (the compiled one: its numbers)
    m = env.unwrapped.model
    speeds, torques, step = [], [], env_module.mujoco.mj_step

    def recorded(model_, data_, *args, **kwargs):
        n = kwargs.get("nstep", args[0] if args else 1)
        speeds.extend([data_.qvel[env._vadr].copy()] * n)    # a step of n: one command for all n (the old way)
        torques.extend([data_.ctrl[env._act] * m.actuator_gear[env._act, 0]] * n)
        step(model_, data_, *args, **kwargs)

    monkeypatch.setattr(env_module.mujoco, "mj_step", recorded)
    for _ in range(steps):
        env.step()
    monkeypatch.undo()
    return spec, env, np.array(speeds), np.array(torques)


@pytest.mark.parametrize("model", ["quadruped", "hexapod", "biped", "phantomx"])
def test_the_torque_speed_line_holds_at_every_physics_step(model, monkeypatch):
    """The line is a motor's: it binds at the speed the joint has in each physics step, not once per control
    step (the issue measured the AX-12A line exceeded by up to 1 N m inside a step, 5 % of lift samples)."""
    steps = 1000 if model == "phantomx" else 300           # its rhythm takes 2 s (500 steps) to start
    spec, env, w, tau = physics_steps(model, steps, monkeypatch)
    assert len(w) == steps * spec.frame_skip               # every physics step seen
    low, high = spec.actuators.torque_range_nm(w)
    assert float(np.max(np.maximum(tau - high, low - tau))) <= 1e-9
    if spec.servo is None:    # a torque source's PD meets its clamp (a servo's motor is on its line at full drive)
        assert (np.isclose(tau, high) | np.isclose(tau, low)).any()      # the limits are met, not idle
    within = np.ptp(tau.reshape(steps, spec.frame_skip, -1), axis=1)
    assert within.max() > 1e-3                             # the command follows the joint inside a control step


def test_the_phantomx_joints_are_position_servos_on_the_goals_the_bus_sends(monkeypatch):
    """The AX-12A's own law at every physics step, on the goal positions ``scpg live --dynamixel`` would send
    for the same targets (tick for tick): the simulation and the robot run the same servo."""
    from scpg.robot.hardware.servos import servo_table
    from scpg.robot.specs import AX_12A, AX_12A_SERVO

    spec = robot_spec("phantomx")
    assert spec.servo == AX_12A_SERVO and spec.actuators == AX_12A
    table = servo_table("phantomx")
    assert len(table.joints) == 18 and [j.joint for j in table.joints] == list(spec.joint_names)
    env = SCPGWrapper(make_base_env("phantomx"), spec, ControllerConfig(seed=3))
    env.reset(seed=3)
    moved = set()
    for _ in range(400):
        env.advance()
        assert env.goal_ticks == table.ticks(env.targets)                        # what the bus carries
        np.testing.assert_allclose(env._goal, table.angles(env.goal_ticks), rtol=0, atol=1e-12)
        moved.add(tuple(env.goal_ticks))
    assert len(moved) > 50                                                        # the legs move


def test_the_position_servos_law():
    """No torque within the compliance margin, the punch past it, full drive past the slope; the motor's speed
    takes its torque down the line (a DC motor), held within the stall torque."""
    from scpg.robot.simulation.env import servo_commands_numpy
    from scpg.robot.specs import AX_12A_SERVO, PositionServo

    law, tick = AX_12A_SERVO, AX_12A_SERVO.tick_rad
    assert (law.margin_ticks, law.slope_ticks, law.punch) == (1.0, 32.0, 32.0 / 1023.0)
    assert tick == pytest.approx(np.radians(0.29), rel=0.015)                   # the e-Manual's 0.29 deg

    def torque(error_ticks, speed=0.0):
        ctrl, i = np.zeros(1), np.zeros(1, np.int64)
        servo_commands_numpy(np.array([error_ticks * tick]), np.zeros(1), np.array([speed]), i, i,
                             law.margin_ticks * tick, law.slope_ticks * tick, law.punch, 1.5, 6.0, i, np.ones(1),
                             -np.full(1, 9.0), np.full(1, 9.0), ctrl)
        return float(ctrl[0])

    assert torque(0.0) == 0.0 and torque(0.99) == 0.0 and torque(-0.99) == 0.0   # within the margin: off
    assert torque(1.0 + 1e-6) == pytest.approx(1.5 * law.punch, rel=1e-3)         # the punch, at once
    assert torque(17.0) == pytest.approx(1.5 * (law.punch + (1 - law.punch) / 2))  # half the slope: half-way
    assert torque(33.0) == pytest.approx(1.5) and torque(200.0) == 1.5 and torque(-200.0) == -1.5
    assert torque(200.0, 3.0) == pytest.approx(0.75)                              # full drive at half no-load
    assert torque(200.0, -3.0) == 1.5 and torque(0.0, 3.0) == pytest.approx(-0.75)  # braking: back-EMF, capped
    assert law.stiffness_nm_per_rad == pytest.approx((1 - law.punch) / (32 * tick))
    with pytest.raises(ConfigError, match="servo.slope_ticks"):
        PositionServo(tick, 1.0, 0.0, 0.03, "none")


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


def test_the_compiled_physics_step_laws_give_the_numpy_numbers_exactly():
    from scpg.jit import compiled
    from scpg.robot.simulation.env import line_commands_numpy, servo_commands_numpy

    line, servo = (compiled("scpg.robot.control.servo_jit", f) for f in ("line_commands", "servo_commands"))
    rng = np.random.default_rng(11)
    for n, nu in ((8, 8), (12, 14), (18, 18)):
        for k in range(30):
            i = lambda: 7 + rng.permutation(n).astype(np.int64)   # noqa: E731 - scattered joint addresses
            act = rng.permutation(nu)[:n].astype(np.int64)
            common = (act, rng.uniform(0.5, 2, n), rng.uniform(-3, -0.5, n), rng.uniform(0.5, 3, n))
            qpos, qvel = rng.normal(0, 0.5, n + 7), rng.normal(0, 8.0, n + 7)
            stall = (1.5, 6.18) if k % 3 else (0.0, 1.0)
            args = (rng.normal(0, 2.0, n), qvel, i(), *stall, *common)
            got, want = np.zeros(nu), np.zeros(nu)
            line(*args, got)
            line_commands_numpy(*args, want)
            assert np.array_equal(got, want)
            goal = qpos[7:] + rng.normal(0, 0.05, n) * (k % 2)         # half of them near the goal (the margin)
            args = (goal, qpos, qvel, i(), i(), 0.005, 0.16, 0.03, 1.5, 6.18, *common)
            got, want = np.zeros(nu), np.zeros(nu)
            servo(*args, got)
            servo_commands_numpy(*args, want)
            assert np.array_equal(got, want)


@pytest.mark.parametrize("model", ["quadruped", "hexapod", "biped", "phantomx"])
def test_a_walk_on_the_compiled_servo_is_the_numpy_servos_walk(model):
    from scpg.robot.simulation.env import line_commands_numpy, pd_commands_numpy, servo_commands_numpy

    def walked(numpy_servo):
        env = SCPGWrapper(make_base_env(model), robot_spec(model), ControllerConfig(seed=2))
        if numpy_servo:
            env._pd, env._line, env._position = pd_commands_numpy, line_commands_numpy, servo_commands_numpy
        env.reset(seed=2)
        q = []
        for _ in range(steps):
            env.advance()
            q.append(env.joint_angles())
        return np.array(q)

    steps = 800 if model == "phantomx" else 200              # its rhythm takes 2 s (500 steps) to start
    compiled_walk = walked(False)
    assert np.ptp(compiled_walk[steps // 2:], axis=0).max() > 0.2       # it walks: the joints swing
    assert np.array_equal(compiled_walk, walked(True))


@pytest.mark.parametrize("model", ["quadruped", "hexapod", "biped", "ant", "phantomx"])
def test_the_compiled_physics_is_the_python_loop_step_for_step(model):
    """A control step's physics in one compiled call (scpg.robot.simulation.physics_jit: MuJoCo's mj_step from numba,
    the servo law between steps) leaves MuJoCo's state exactly where the Python loop does, for each servo law (held
    commands: the Ant; the torque line: the quadruped, hexapod, biped; the position servo: the PhantomX)."""
    from scpg.robot.simulation.headless import mujoco

    envs = [make_robot_env(model, controller=ControllerConfig(seed=3)) for _ in range(2)]
    fast, slow = envs
    if fast._compiled_physics is None:
        pytest.skip("numba not installed")
    slow._compiled_physics = None
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    for env in envs:
        env.reset(seed=3)
    states = []
    for _ in range(60):
        row = []
        for env in envs:
            env.advance()
            m, d = env.unwrapped.model, env.unwrapped.data
            state = np.empty(mujoco.mj_stateSize(m, kind))
            mujoco.mj_getState(m, d, state, kind)
            row.append(np.concatenate([state, d.cfrc_ext.ravel()]))   # cfrc_ext: mj_rnePostConstraint ran too
        np.testing.assert_array_equal(row[0], row[1])
        states.append(row[0])
    assert np.ptp(np.array(states)[:, 1:], axis=0).max() > 0.01       # the robot moved: real steps were compared
