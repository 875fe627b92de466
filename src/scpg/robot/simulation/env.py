"""The closed loop as a Gymnasium wrapper: any robot of :mod:`scpg.robot.simulation.models`, driven by the sCPG.

``SCPGWrapper(env, spec)`` reads the foot contact forces from the wrapped MuJoCo
environment, feeds them through the FSR to the sCPG, turns the leg phases into
joint targets and the targets into motor commands with a PD controller, then
steps the wrapped environment. Its action (``action=``):

* ``"residual"`` (default): an optional residual added to the joint targets (rad, within
  +-:data:`RESIDUAL_RAD`; zeros or ``None`` = the pure sCPG gait), so a learning agent can sit on top;
* ``"command"``: the descending drive ``[left, right]`` (:mod:`scpg.robot.control.pattern`: 1 = nominal
  stride, 0 = stand, < 0 = that side steps backwards, within +-:data:`~scpg.robot.control.pattern.DRIVE_MAX`);
  equal drives walk straight, ``right > left`` turns left (+yaw). ``None`` keeps the last drive.

Between steps, :meth:`SCPGWrapper.set_command` sets speed, turn or a held heading and
:meth:`SCPGWrapper.set_gait` switches gait. ``obs, reward, terminated, truncated, info = env.step(action)``:
the observation is the wrapped one plus ``[voltage_v, ref_rate_hz, drive_A,
hip_ramp_A]``; ``info["scpg"]`` holds the controller's state and the foot forces;
``terminated`` is the robot's fall rule.
"""

from __future__ import annotations

from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium.spaces import Box

from scpg.errors import check_choice
from scpg.jit import HAVE_NUMBA, compiled
from scpg.model.network import HALF_CENTRE
from scpg.robot.compose import Body, Camera, ControllerConfig, FootSensors, Physics, World
from scpg.robot.control.controller import Proprioception, SCPGController
from scpg.robot.control.pattern import DRIVE_MAX, Steering
from scpg.robot.simulation.contract import check_contract
from scpg.robot.simulation.headless import mujoco  # noqa: I001 - before Gymnasium imports MuJoCo
from scpg.robot.simulation.models import (
    FootContacts,
    RobotSpec,
    foot_ids,
    is_fallen,
    make_base_env,
    nominal_foot_force_n,
    robot_spec,
    shift_root,
)
from scpg.sensors.fsr import FSRModel

#: Bound of the residual action, rad.
RESIDUAL_RAD = 0.5
#: ``action`` values of :class:`SCPGWrapper`.
ACTION_MODES = ("residual", "command")
#: Geom types whose foot point is the lower end of their axis.
CAPSULES = (int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_CYLINDER))


def pd_commands_numpy(targets, qpos, qvel, mass_matrix, qadr, vadr, m_diag, kp, kd, leg_phase, duty, accept_gain,
                      accept_fraction, last_targets, last_velocity, first, dt, f_velocity, f_inertia, stall_nm,
                      no_load_rad_s, act, gear, ctrl_lo, ctrl_hi, ctrl):
    """:func:`scpg.robot.control.servo_jit.pd_commands` in numpy: the reference it is tested against, and the
    servo where numba is not."""
    if accept_fraction > 0.0:
        into_stance = (leg_phase - (1.0 - duty)) / (duty * accept_fraction)
        g = np.where(into_stance >= 0.0, accept_gain + (1.0 - accept_gain) * np.minimum(into_stance, 1.0), 1.0)
        kp, kd = kp.copy(), kd.copy()
        m = 2 * len(g)
        kp[1:m:2] *= g
        kd[1:m:2] *= np.sqrt(g)
    w = qvel[vadr]
    torque = kp * (targets - qpos[qadr])
    if f_velocity or f_inertia:
        if first:
            last_targets[:], last_velocity[:] = targets, 0.0
        velocity = (targets - last_targets) / dt
        accel = (velocity - last_velocity) / dt
        last_targets[:], last_velocity[:] = targets, velocity
        torque += kd * (f_velocity * velocity - w) + f_inertia * mass_matrix[m_diag] * accel
    else:
        torque -= kd * w
    if stall_nm > 0.0:
        high = stall_nm * np.maximum(0.0, 1.0 - np.maximum(w, 0.0) / no_load_rad_s)
        low = -stall_nm * np.maximum(0.0, 1.0 + np.minimum(w, 0.0) / no_load_rad_s)
        torque = np.minimum(np.maximum(torque, low), high)
    ctrl[:] = 0.0
    ctrl[act] = np.minimum(np.maximum(torque / gear, ctrl_lo), ctrl_hi)


def line_commands_numpy(torque, qvel, vadr, stall_nm, no_load_rad_s, act, gear, ctrl_lo, ctrl_hi, ctrl):
    """:func:`scpg.robot.control.servo_jit.line_commands` in numpy (the reference, and where numba is not)."""
    t = torque
    if stall_nm > 0.0:
        w = qvel[vadr]
        high = stall_nm * np.maximum(0.0, 1.0 - np.maximum(w, 0.0) / no_load_rad_s)
        low = -stall_nm * np.maximum(0.0, 1.0 + np.minimum(w, 0.0) / no_load_rad_s)
        t = np.minimum(np.maximum(t, low), high)
    ctrl[act] = np.minimum(np.maximum(t / gear, ctrl_lo), ctrl_hi)


def servo_commands_numpy(goal, qpos, qvel, qadr, vadr, margin_rad, slope_rad, punch, stall_nm, no_load_rad_s, act,
                         gear, ctrl_lo, ctrl_hi, ctrl):
    """:func:`scpg.robot.control.servo_jit.servo_commands` in numpy (the reference, and where numba is not)."""
    e = goal - qpos[qadr]
    a = np.abs(e)
    u = np.where(a > margin_rad, np.minimum(1.0, punch + (1.0 - punch) * (a - margin_rad) / slope_rad), 0.0)
    u = np.where(e < 0.0, -u, u)
    t = stall_nm * (u - qvel[vadr] / no_load_rad_s)
    t = np.minimum(np.maximum(t, -stall_nm), stall_nm)
    ctrl[act] = np.minimum(np.maximum(t / gear, ctrl_lo), ctrl_hi)


class SCPGWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Closed-loop sCPG control of a MuJoCo walker (see the module docstring).

    Parameters
    ----------
    env : the robot's Gymnasium environment (``make_base_env``).
    spec : its :class:`RobotSpec` (legs, gait, PD gains, time scale).
    controller : the controller (:class:`~scpg.robot.compose.ControllerConfig`); what it leaves to the
        robot (gait, mapping, time scale, the FSRs) is the spec's. FSRs left unset are sized for the
        robot's nominal stance load (:meth:`FSRModel.sized_for` of :func:`nominal_foot_force_n`).
    action : ``"residual"`` or ``"command"`` (see the module docstring).
    """

    def __init__(self, env: gym.Env, spec: RobotSpec, controller: ControllerConfig = ControllerConfig(),
                 action: str = "residual"):
        gym.utils.RecordConstructorArgs.__init__(self, spec=spec, controller=controller, action=action)
        self.action_mode = check_choice("action", action, list(ACTION_MODES))
        gym.Wrapper.__init__(self, env)
        self.robot = spec
        base = self._base = cast(Any, env.unwrapped)   # the MuJoCo env, fixed for the wrapper's life (walked once)
        m = base.model
        check_contract(spec, m)               # every joint, actuator, foot and body the loop reads: one line if not
        controller = controller.resolved(spec)           # the robot's gait, mapping and time scale where unset
        chain = controller.sensors
        self.sensors = FootSensors(chain.fsr or FSRModel().sized_for(nominal_foot_force_n(base, spec)),
                                   tuple(leg.name for leg in spec.legs), chain.feet)
        self.controller = SCPGController(spec.legs, controller, spec.gait_parameters, controller.timing,
                                         nominal_foot_force_n(base, spec))
        self.steering = Steering()
        joints = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in spec.joint_names]
        self._qadr = m.jnt_qposadr[joints].astype(np.int64)      # int64 indices: the compiled servo's
        self._vadr = m.jnt_dofadr[joints].astype(np.int64)
        actuator_of = {int(m.actuator_trnid[a, 0]): a for a in range(m.nu)}
        self._act = np.array([actuator_of[j] for j in joints], dtype=np.int64)
        self._gear = m.actuator_gear[self._act, 0]
        self._ctrl_lo, self._ctrl_hi = np.ascontiguousarray(m.actuator_ctrlrange[self._act].T)
        self._feet = foot_ids(base, spec)
        self._contacts = FootContacts(m, self._feet)
        self._capsule_half = np.where(np.isin(m.geom_type[self._feet], CAPSULES), m.geom_size[self._feet, 1], 0.0)
        self._capsule_feet = bool(np.any(self._capsule_half))
        self._body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, spec.body)
        self.course = getattr(base, "scpg_course", None)   # a course's layout (its floor's height), or None
        n = len(spec.joint_names)
        if action == "residual":
            self.action_space = Box(-RESIDUAL_RAD, RESIDUAL_RAD, (n,), np.float64)
        else:
            self.action_space = Box(-DRIVE_MAX, DRIVE_MAX, (2,), np.float64)
        lo = np.concatenate([env.observation_space.low, [0.0, 0.0, -1.0, -1.0]])
        hi = np.concatenate([env.observation_space.high, [5.0, np.inf, 1.0, 1.0]])
        self.observation_space = Box(lo, hi, dtype=np.float64)
        self.foot_forces = np.zeros(len(spec.legs))
        self.targets = np.zeros(n)
        self._kp, self._kd = np.full(n, float(spec.kp)), np.full(n, float(spec.kd))
        if spec.abduction_gains is not None:          # the joints after the legs' pairs
            self._kp[2 * len(spec.legs):], self._kd[2 * len(spec.legs):] = spec.abduction_gains
        self._m_diag = (m.M_rowadr + m.M_rownnz - 1)[self._vadr].astype(np.int64)   # joints' diagonal in data.M (CSR)
        self._phase_mapping = self.controller.params.mapping == "phase"
        self._dt = float(base.dt)                  # model.opt.timestep x frame_skip, fixed
        self._no_legs, self._ctrl = np.zeros(0), np.zeros(m.nu)
        limits = spec.actuators           # the servo's constants: feedforward, then the torque-speed line (0: none)
        self._servo = (*map(float, spec.feedforward), *((float(limits.stall_torque_nm), float(limits.no_load_speed_rad_s))
                                                        if limits is not None else (0.0, 1.0)))
        self._pd = (compiled("scpg.robot.control.servo_jit", "pd_commands") if HAVE_NUMBA  # a call per control step
                    else pd_commands_numpy)
        self._line = (compiled("scpg.robot.control.servo_jit", "line_commands") if HAVE_NUMBA  # a call per physics
                      else line_commands_numpy)                                               # step
        self._position = (compiled("scpg.robot.control.servo_jit", "servo_commands") if HAVE_NUMBA
                          else servo_commands_numpy)
        self._torque = np.zeros(n)                 # a torque source's PD torque of this control step, N m
        self._goal = np.zeros(n)                   # a position servo's goal, rad (on its tick grid)
        self._ticks: list[int] = []                # ... and in ticks, as the bus sends it
        self._unit = (np.arange(n, dtype=np.int64), np.ones(n), np.full(n, -np.inf), np.full(n, np.inf))
        if spec.servo is not None:
            from scpg.robot.hardware.servos import servo_table_of

            self.servo_table = servo_table_of(spec)
            t, model = self.servo_table, self.servo_table.model
            self._tick_grid = (np.array([j.direction for j in t.joints], float) * model.ticks_per_rad,
                               np.array([j.zero_rad for j in t.joints]), model)
        self._compiled_physics = None       # a control step's physics in one call (physics_jit), where numba is
        if HAVE_NUMBA:
            self._compiled_physics = compiled("scpg.robot.simulation.physics_jit", "physics_steps")
            law = 0 if limits is None else (2 if spec.servo is not None else 1)   # physics_jit's HELD, LINE, POSITION
            servo = spec.servo
            self._physics_args = (m._address, base.data._address, int(base.frame_skip), law, self._ctrl,
                                  base.data.ctrl, self._torque, self._goal, base.data.qpos, base.data.qvel, self._qadr,
                                  self._vadr, *((servo.margin_ticks * servo.tick_rad, servo.slope_ticks * servo.tick_rad,
                                                 float(servo.punch)) if servo is not None else (0.0, 1.0, 0.0)),
                                  *self._servo[2:], self._act, self._gear, self._ctrl_lo, self._ctrl_hi)
            spare = mujoco.MjData(m)          # loaded (compiled, or read from numba's cache) on a throwaway copy
            self._compiled_physics(m._address, spare._address, 0, *self._physics_args[3:])
        if limits is not None or self._compiled_physics is not None:   # the servo law, or the line, at every
            base.do_simulation = self._physics                          # physics step: the physics is ours
        self._last_targets, self._last_velocity = np.zeros(n), np.zeros(n)   # the feedforward's derivatives
        self._first = True                                                 # (none yet: set at the first step)

    @property
    def dt(self) -> float:
        """Control period, s of robot time."""
        return self._dt

    def _observe(self, obs) -> np.ndarray:
        c = self.controller
        u, v = c.motor.drive(HALF_CENTRE[0])
        return np.concatenate([np.asarray(obs, dtype=float), [c.voltage_v, c.ref_rate_hz, u, v]])

    def pd_control(self, targets: np.ndarray) -> np.ndarray:
        """Motor commands (actuator units) that pull the joints to ``targets`` (rad).

        torque = kp (q* - q) + kd (f_v dq*/dt - dq/dt) + f_i M_jj d2q*/dt2, with ``(f_v, f_i)`` the
        spec's ``feedforward``, ``M_jj`` each joint's diagonal of the mass matrix (its inertia, armature
        included) and the target's derivatives taken over the control period; with
        ``load_acceptance`` the lift joints' gains ramp up over early stance; the torque is then held within
        the spec's ``actuators`` torque-speed line. Compiled (:mod:`scpg.robot.control.servo_jit`) where numba
        is, else :func:`pd_commands_numpy`: the same numbers.
        """
        data = self._base.data
        robot, c = self.robot, self.controller
        if robot.servo is not None:
            self._send_goal(targets)
            self._servo_step()
            return self._ctrl.copy()
        if robot.load_acceptance is not None and self._phase_mapping:
            (gain, fraction), leg_phase, duty = robot.load_acceptance, c.leg_phase, c.duty_factor
        else:
            gain, fraction, leg_phase, duty = 1.0, 0.0, self._no_legs, 1.0
        if robot.actuators is None:
            self._pd(np.ascontiguousarray(targets, dtype=float), data.qpos, data.qvel, data.M, self._qadr,
                     self._vadr, self._m_diag, self._kp, self._kd, leg_phase, float(duty), float(gain), float(fraction),
                     self._last_targets, self._last_velocity, int(self._first), self._dt, *self._servo, self._act,
                     self._gear, self._ctrl_lo, self._ctrl_hi, self._ctrl)
        else:                          # the PD torque, N m; the line and the actuator's units at each physics step
            self._pd(np.ascontiguousarray(targets, dtype=float), data.qpos, data.qvel, data.M, self._qadr,
                     self._vadr, self._m_diag, self._kp, self._kd, leg_phase, float(duty), float(gain), float(fraction),
                     self._last_targets, self._last_velocity, int(self._first), self._dt, *self._servo[:2], 0.0, 1.0,
                     *self._unit, self._torque)
            self._line_step()
        self._first = False
        return self._ctrl.copy()

    def _line_step(self) -> None:
        """A torque source's commands into ``_ctrl`` for the physics step about to be taken (its speeds now)."""
        self._line(self._torque, self._base.data.qvel, self._vadr, *self._servo[2:], self._act, self._gear,
                   self._ctrl_lo, self._ctrl_hi, self._ctrl)

    def _servo_step(self) -> None:
        """A position servo's commands into ``_ctrl`` for the physics step about to be taken, towards ``_goal``."""
        law, data = self.robot.servo, self._base.data
        self._position(self._goal, data.qpos, data.qvel, self._qadr, self._vadr, law.margin_ticks * law.tick_rad,
                       law.slope_ticks * law.tick_rad, law.punch, *self._servo[2:], self._act, self._gear,
                       self._ctrl_lo, self._ctrl_hi, self._ctrl)

    def _send_goal(self, targets) -> None:
        """The goal positions of ``targets`` (rad) as the bus carries them: ticks of the servo table
        (``scpg live --dynamixel`` sends the same), and the angles (rad) they stand for."""
        scale, zero, model = self._tick_grid
        ticks = np.clip(np.rint(model.centre_tick + scale * (np.asarray(targets, float) - zero)), model.min_tick,
                        model.max_tick)
        self._ticks = ticks.astype(int).tolist()
        self._goal[:] = zero + (ticks - model.centre_tick) / scale

    @property
    def goal_ticks(self) -> list[int]:
        """The goal positions (ticks) last sent to a position-servo robot's servos ([] for torque sources)."""
        return list(self._ticks)

    def _physics(self, ctrl, n_frames: int) -> None:
        """``n_frames`` physics steps, the servo law (or the torque source's line) at each: ``ctrl`` is the first
        step's commands, as :meth:`pd_control` made them (the base environment's ``do_simulation``)."""
        base = self._base
        m, d = base.model, base.data
        if self._compiled_physics is not None and n_frames == self._physics_args[2]:
            if self.robot.actuators is None:           # no servo law: the commands given, held (MuJoCo's own env)
                self._ctrl[:] = ctrl
            self._compiled_physics(*self._physics_args)
            return
        if self.robot.actuators is None:           # another number of frames: the base environment's do_simulation
            d.ctrl[:] = ctrl
            mujoco.mj_step(m, d, nstep=n_frames)
            mujoco.mj_rnePostConstraint(m, d)
            return
        step = self._servo_step if self.robot.servo is not None else self._line_step
        for k in range(n_frames):
            if k:
                step()
            d.ctrl[:] = self._ctrl
            mujoco.mj_step(m, d)
        mujoco.mj_rnePostConstraint(m, d)    # the contact forces Gymnasium's environments read after a step

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset the robot; the network too, unless ``options={"keep_network": True}`` (e.g. after a fall)."""
        obs, info = self.env.reset(seed=seed, options=options)
        fresh = self.controller.t_s == 0.0
        if not fresh and not (options or {}).get("keep_network"):
            self.controller.reset()
        elif self.controller.reflexes is not None:
            self.controller.reflexes.reset(keep_weight=True)   # put back: its legs and attitude start again
        self.foot_forces = np.zeros(len(self.robot.legs))
        self._first = True
        return self._observe(obs), info

    def set_command(self, speed: float | None = None, turn: float | None = None,
                    heading_deg: float | None = None, hold_heading: bool | None = None) -> None:
        """Speed (stride scale, 0 stand) and turn (-1..1, > 0 left); a ``heading_deg`` (world yaw, deg) is then held
        by steering, until ``hold_heading=False``. Applied from the next step (low-passed, ``drive_tau_s``).
        A planar robot refuses a turn or a heading (:func:`~scpg.robot.compose.check_turnable`)."""
        from scpg.robot.compose import check_turnable

        check_turnable(self.robot, "turn", turn or 0.0, "heading_deg", heading_deg)
        fields_ = {k: v for k, v in (("speed", speed), ("turn", turn)) if v is not None}
        if heading_deg is not None:
            fields_["heading"] = heading_deg
        if hold_heading is False:
            fields_["heading"] = None
        self.steering.apply(fields_)
        self._steer()

    def _steer(self) -> None:
        s = self.steering
        self.controller.set_drives(*s.drives(self.body_yaw() if s.heading_deg is not None else None))

    def set_gait(self, name: str, transition_ms: float | None = None) -> None:
        """Switch gait online (:meth:`SCPGController.set_gait`)."""
        if transition_ms is None:
            self.controller.set_gait(name)
        else:
            self.controller.set_gait(name, transition_ms)

    def step(self, action=None):
        obs, reward, terminated, truncated, info = self.env.step(self.pd_control(self._control(action)))
        fallen = self._fallen()
        info = dict(info)
        info["scpg"] = {**self.controller.state().to_json(), "foot_forces_n": self.foot_forces.tolist(), "fallen": fallen}
        return self._observe(obs), float(reward), bool(terminated or fallen), truncated, info

    def advance(self, action=None) -> bool:
        """One control step as :meth:`step` takes it (same physics, same controller), without the
        Gymnasium observation, reward and wrapper chain: the headless runner's path. Returns whether
        the robot has fallen (the base environments here never terminate by themselves: the Ant runs
        with ``terminate_when_unhealthy=False``). Read the controller's :meth:`~SCPGController.state`
        for the rest."""
        base = self._base
        base.do_simulation(self.pd_control(self._control(action)), base.frame_skip)
        return self._fallen()

    def _fallen(self) -> bool:
        """The robot's fall rule (:func:`~scpg.robot.simulation.models.is_fallen`), on a course over its floor."""
        data = self._base.data
        if self.course is None:
            return is_fallen(self.robot, data, self._body)
        return is_fallen(self.robot, data, self._body, self.course.height_m(float(data.xpos[self._body][0])))

    def put_back_at(self, x_m: float, y_m: float) -> None:
        """After a reset on a course: move the robot, as the reset left it, to ``(x_m, y_m)`` (m, world; a planar
        robot's y stays), raised by the course floor's highest mean height within 0.5 m of there plus its rough
        stretches' 3 RMS, so that it stands where it fell, facing along the course, and drops onto the floor."""
        base, course = self._base, self.course
        pos = base.data.xpos[self._body]
        near = np.linspace(x_m - 0.5, x_m + 0.5, 11)
        rough = max((s["roughness_m"] for s in course.segments if s["x0_m"] - 0.5 <= x_m <= s["x1_m"] + 0.5),
                    default=0.0)
        lift = float(np.max(course.height_m(near))) + 3.0 * rough
        shift_root(base.model, base.data, np.array([x_m - pos[0], 0.0 if self.robot.planar else y_m - pos[1], lift]))

    def _control(self, action) -> np.ndarray:
        """Read the feet, apply the action, step the controller: the joint targets (rad) of this step."""
        base = self._base
        self.foot_forces = self._contacts.forces_n(base.data)
        if self.action_mode == "command" and action is not None:
            left, right = np.clip(np.asarray(action, dtype=float), -DRIVE_MAX, DRIVE_MAX)
            self.controller.set_drives(float(left), float(right))
        elif self.steering.heading_deg is not None:
            self._steer()
        reading_v = self.sensors.reading_v(self.foot_forces)
        proprio = Proprioception(self.foot_forces, self.body_attitude(), self.sensors.voltages_v) \
            if self.controller.reflexes is not None else None
        targets = self.controller.step(self.dt, reading_v, proprio)
        if self.action_mode == "residual" and action is not None:
            targets = targets + np.clip(np.asarray(action, dtype=float), -RESIDUAL_RAD, RESIDUAL_RAD)
        self.targets = targets
        return targets

    def joint_angles(self) -> np.ndarray:
        """Measured hip and lift angles (rad), ordered like the targets: ``[hip_0, lift_0, hip_1, ...]``."""
        return self._base.data.qpos[self._qadr].copy()

    def body_position(self) -> np.ndarray:
        """The body's position in the world, m."""
        return self._base.data.xpos[self._body].copy()

    def foot_positions(self) -> np.ndarray:
        """World position of every foot, (legs, 3) m: a sphere's centre, a capsule's lower end (the Ant's toes)."""
        d = self._base.data
        pos = d.geom_xpos[self._feet]                 # a copy (an index array)
        if not self._capsule_feet:                    # spheres: the centres
            return pos
        axis = d.geom_xmat[self._feet].reshape(-1, 3, 3)[:, :, 2] * self._capsule_half[:, None]
        return np.where((axis[:, 2] > 0)[:, None], pos - axis, pos + axis)

    def body_attitude(self) -> tuple[float, float]:
        """The body's roll (+: left side up) and pitch (+: nose down), rad (ZYX angles of its frame)."""
        r = self._base.data.xmat[self._body]
        return float(np.arctan2(r[7], r[8])), float(np.arcsin(min(1.0, max(-1.0, -r[6]))))

    def body_yaw(self) -> float:
        """The body's heading about the world z axis, rad."""
        r = self._base.data.xmat[self._body]
        return float(np.arctan2(r[3], r[0]))

    def actuator_power(self) -> float:
        """Mechanical power of the leg actuators now, W: sum of |joint torque x joint velocity|."""
        d = self._base.data
        return float(np.add.reduce(np.abs(d.qfrc_actuator[self._vadr] * d.qvel[self._vadr])))   # np.sum's sum, less overhead

    @property
    def mass_kg(self) -> float:
        """The robot's total mass (payload included), kg."""
        return float(np.sum(self._base.model.body_mass))


def make_robot_env(body: Body | str = Body(), world: World = World(), controller: ControllerConfig = ControllerConfig(),
                   camera: Camera | None = None, action: str = "residual", physics: Physics = Physics()) -> SCPGWrapper:
    """A robot under closed-loop sCPG control, ready for ``reset``/``step``: its body (or a model name), the
    world it walks in, its controller, a camera to render it (None: no rendering) and MuJoCo's step."""
    body = Body(model=body) if isinstance(body, str) else body
    spec = robot_spec(body.model)
    course = None
    if world.course is not None:
        from scpg.robot.compose import course_layout

        course = course_layout(world.course, spec.name)
    env = make_base_env(spec.name, body.payload_kg, world.friction, world.slope_deg,
                        "rgb_array" if camera is not None else None, *((camera.width, camera.height) if camera
                                                                       else (480, 360)),
                        world.roughness_m, world.seed, course=course, physics=physics)
    return SCPGWrapper(env, spec, controller, action)
