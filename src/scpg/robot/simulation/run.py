"""``scpg robot``: one closed-loop walk and its record (:class:`Walk`).

:func:`walk` runs a robot under the sCPG for ``duration_s`` of robot time and keeps
per-control-step traces. After a fall it counts the fall, puts the robot back
(the network keeps running) and goes on, so ``distance_m`` adds up the walking
before and after. ``realtime=True`` paces the loop against the wall clock and
counts the control steps that finished after their deadline.

On a course (:class:`~scpg.robot.compose.World` ``course``) the floor is the course's, its load goes on and off
in time (:class:`CourseLoad`), a fallen robot is put back where it fell, and the walk stops where the body leaves the
course (``Walk.course``). Every walk also records which of its bodies touch the floor (:class:`GroundRecorder`), for
the falls, jams and sags of :mod:`scpg.robot.simulation.measures`.

What is measured of a walk is :mod:`scpg.robot.simulation.measures`; its figure, video and files are
:mod:`scpg.robot.simulation.report`.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from scpg.errors import ConfigError
from scpg.model.network import HALF_CENTRE
from scpg.robot.compose import FALL_GUARD_FALLS, FALL_GUARD_WINDOW_S, WalkPlan
from scpg.robot.config import WalkConfig
from scpg.robot.control.pacing import Pacer
from scpg.robot.control.pattern import parse_commands
from scpg.robot.simulation.env import make_robot_env
from scpg.robot.simulation.headless import mujoco
from scpg.robot.simulation.models import foot_ids


@dataclass(kw_only=True)
class Walk:
    """What a walk recorded: traces (one row per control step), the network run, frames and timing, and what it
    was asked: its ``plan``, and the command line's flat ``config`` where it was given one (else None)."""

    config: WalkConfig | None
    plan: WalkPlan
    traces: dict[str, np.ndarray]
    network_result: object
    leg_names: tuple[str, ...]
    groups: tuple[str, ...]
    time_scale: float
    falls: int
    distance_m: float
    loop_wall_s: float
    frames: list = field(default_factory=list)
    missed_deadlines: int = 0
    max_lateness_ms: float = 0.0
    max_step_compute_ms: float = 0.0
    missed_at_s: list = field(default_factory=list)
    lockups: list = field(default_factory=list)
    mass_kg: float = 0.0
    gaits: list = field(default_factory=list)
    fall_steps: list = field(default_factory=list)    # control steps after which the robot was put back
    reflex_counts: dict | None = None                 # what the reflexes did (None: none ran)
    stood_at_s: float | None = None                   # when the fall guard made the robot stand (None: never)
    state: dict = field(default_factory=dict)         # MuJoCo's state each control step (:class:`StateRecorder`)
    ground: dict = field(default_factory=dict)        # the body on the floor, its position, the mass (GroundRecorder)
    course: dict | None = None                        # on a course: when it left it and how, and the load's times


class TraceRecorder:
    """One row per control step of what a walk is judged by (robot frame: x from the start, summed over falls)."""

    def __init__(self, n_steps: int, n_legs: int, n_joints: int | None = None):
        self.traces = {k: np.zeros(n_steps) for k in ("t_s", "x_m", "y_m", "z_m", "voltage_v", "fsr_voltage_v",
                                                      "ref_rate_hz", "drive_a", "phase_a_rad")}
        self.traces["foot_force_n"] = np.zeros((n_steps, n_legs))
        self.traces["lift_q_rad"] = np.zeros((n_steps, n_legs))
        self.traces["hip_q_rad"] = np.zeros((n_steps, n_legs))
        self.traces["foot_xyz_m"] = np.zeros((n_steps, n_legs, 3))
        for k in ("yaw_rad", "roll_rad", "pitch_rad", "power_w", "drive_left", "drive_right", "cpg_frequency_hz"):
            self.traces[k] = np.zeros(n_steps)
        self.traces["target_q_rad"] = np.zeros((n_steps, n_joints or 2 * n_legs))
        self.traces["q_rad"] = np.zeros((n_steps, n_joints or 2 * n_legs))     # measured, the targets' order
        self._n = 2 * n_legs
        self.traces["foot_fsr_v"] = np.zeros((n_steps, n_legs))
        self.traces["phase_b_rad"] = np.zeros(n_steps)

    def record(self, k: int, t_s: float, x_m: float, env) -> None:
        """Row ``k``: robot time (s), the body's x along the walk (m), and the rest read from ``env``."""
        tr, ctrl = self.traces, env.controller
        pos = env.body_position()
        tr["t_s"][k] = t_s
        tr["x_m"][k], tr["y_m"][k], tr["z_m"][k] = x_m, pos[1], pos[2]
        tr["voltage_v"][k], tr["ref_rate_hz"][k] = ctrl.voltage_v, ctrl.ref_rate_hz    # as ctrl.state() has them
        tr["fsr_voltage_v"][k] = ctrl.fsr_voltage_v
        tr["drive_a"][k] = ctrl.motor.drive(HALF_CENTRE[0])[0]
        tr["phase_a_rad"][k] = ctrl.motor.phase_rad(HALF_CENTRE[0])
        tr["foot_force_n"][k] = env.foot_forces
        q = env.joint_angles()
        tr["hip_q_rad"][k], tr["lift_q_rad"][k] = q[0:self._n:2], q[1:self._n:2]
        tr["q_rad"][k] = q
        tr["foot_xyz_m"][k] = env.foot_positions()
        tr["yaw_rad"][k] = env.body_yaw()
        tr["roll_rad"][k], tr["pitch_rad"][k] = env.body_attitude()
        tr["power_w"][k] = env.actuator_power()
        tr["drive_left"][k], tr["drive_right"][k] = ctrl.drive.left, ctrl.drive.right
        tr["target_q_rad"][k] = env.targets
        tr["foot_fsr_v"][k] = env.sensors.voltages_v         # each foot's FSR at this step's reading, before the mean
        tr["phase_b_rad"][k] = ctrl.motor.phase_rad(HALF_CENTRE[1])
        tr["cpg_frequency_hz"][k] = ctrl.motor.frequency_hz()     # online, network time; NaN before two bursts


class StateRecorder:
    """One row per control step of MuJoCo's own state, for the ROS view of a walk (:mod:`scpg.robot.mcap_log`):
    ``qpos`` and ``qvel`` (the model's), ``effort_nm`` (each driven joint's actuator torque over the step, the
    targets' order), and each foot's contact wrench from the floor: ``foot_force_n`` (world frame, N) and
    ``foot_torque_nm`` (about the foot geom's centre, world frame, N m), from the step's last contacts. It only
    reads: the walk is the same with it."""

    def __init__(self, n_steps: int, env):
        self._model = m = env.unwrapped.model
        self._data = env.unwrapped.data
        joints = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in env.robot.joint_names]
        self._vadr = m.jnt_dofadr[joints]
        self._feet = foot_ids(env.unwrapped, env.robot)
        self._on_world = (m.geom_bodyid == 0).tolist()
        self._foot_of = [-1] * m.ngeom
        for k, g in enumerate(self._feet.tolist()):
            self._foot_of[g] = k
        self._wrench = np.zeros(6)
        self._n_legs = n_legs = len(self._feet)
        self._wrenches = np.zeros((n_steps, n_legs, 6))         # force, then torque: one write a step
        self.state = {"qpos": np.zeros((n_steps, m.nq)), "qvel": np.zeros((n_steps, m.nv)),
                      "effort_nm": np.zeros((n_steps, len(joints))), "foot_force_n": self._wrenches[:, :, :3],
                      "foot_torque_nm": self._wrenches[:, :, 3:]}

    def record(self, k: int) -> None:
        d, st = self._data, self.state
        st["qpos"][k] = d.qpos
        st["qvel"][k] = d.qvel
        st["effort_nm"][k] = d.qfrc_actuator[self._vadr]
        if d.ncon == 0:
            return
        on_world, foot_of, wrench, model = self._on_world, self._foot_of, self._wrench, self._model
        con = d.contact
        frames = pos = centres = acc = None
        for i, (g1, g2) in enumerate(con.geom.tolist()):
            if on_world[g1] and foot_of[g2] >= 0:
                f, sign = foot_of[g2], 1.0         # the contact normal points from geom1 to geom2
            elif on_world[g2] and foot_of[g1] >= 0:
                f, sign = foot_of[g1], -1.0
            else:
                continue
            if frames is None:                     # plain floats: numpy's small-array calls cost more than this
                frames, pos, centres = con.frame.tolist(), con.pos.tolist(), d.geom_xpos[self._feet].tolist()
                acc = [[0.0] * 6 for _ in range(self._n_legs)]
            mujoco.mj_contactForce(model, d, i, wrench)
            a, b, c = wrench[:3].tolist()
            a, b, c = sign * a, sign * b, sign * c
            r, p, o = frames[i], pos[i], centres[f]      # frame rows: the normal, then the two tangents
            fx, fy, fz = r[0] * a + r[3] * b + r[6] * c, r[1] * a + r[4] * b + r[7] * c, r[2] * a + r[5] * b + r[8] * c
            px, py, pz = p[0] - o[0], p[1] - o[1], p[2] - o[2]
            w = acc[f]                             # the floor's force on the foot, and its torque about the centre
            w[0] += fx
            w[1] += fy
            w[2] += fz
            w[3] += py * fz - pz * fy
            w[4] += pz * fx - px * fz
            w[5] += px * fy - py * fx
        if acc is not None:
            self._wrenches[k] = acc


def body_name(model, body: int) -> str:
    """A body's name in ``model``; an unnamed one (the hexapod's lower legs) is named by its parent's chain and its
    place among the parent's children, e.g. the hexapod's ``L1/0``, so that no two share a name."""
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body)
    if name:
        return name
    parent = int(model.body_parentid[body])
    siblings = [b for b in range(model.nbody) if b != 0 and int(model.body_parentid[b]) == parent]
    return f"{body_name(model, parent) if parent else 'world'}/{siblings.index(body)}"


class GroundRecorder:
    """One row per control step of what tells a fall, a jam and a sag apart (:mod:`scpg.robot.simulation.measures`):
    ``on_floor`` (a flag per robot body, :attr:`bodies`: one of its geoms that is not a foot touches a geom of the
    world, the floor or a course's patch) and ``xyz_m`` (the spec's body in the world, m); ``mass_kg`` (the robot's
    mass, a course's load included) is filled in at the end (:meth:`masses`). It only reads: the walk is the same
    with it."""

    def __init__(self, n_steps: int, env):
        self._model = m = env.unwrapped.model
        self._data = env.unwrapped.data
        self._body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, env.robot.body)
        feet = set(foot_ids(env.unwrapped, env.robot).tolist())
        owners = sorted({int(m.geom_bodyid[g]) for g in range(m.ngeom) if m.geom_bodyid[g] != 0 and g not in feet})
        self.bodies = tuple(body_name(m, b) for b in owners)
        self._column = [owners.index(int(m.geom_bodyid[g])) if m.geom_bodyid[g] != 0 and g not in feet else -1
                        for g in range(m.ngeom)]            # plain lists: a control step reads a few contacts
        self._world = (m.geom_bodyid == 0).tolist()
        self.ground = {"on_floor": np.zeros((n_steps, len(owners)), dtype=bool), "xyz_m": np.zeros((n_steps, 3)),
                       "mass_kg": np.zeros(n_steps), "bodies": self.bodies}

    def record(self, k: int) -> None:
        d = self._data
        self.ground["xyz_m"][k] = d.xpos[self._body]
        if d.ncon == 0:
            return
        world, column, row = self._world, self._column, None
        for g1, g2 in d.contact.geom.tolist():
            c = column[g2] if world[g1] else column[g1] if world[g2] else -1
            if c >= 0:
                if row is None:
                    row = self.ground["on_floor"][k]
                row[c] = True

    def masses(self, mass_kg: float, load=None) -> None:
        """Fill ``mass_kg``: the robot's ``mass_kg`` at every step, plus a course's ``load`` while it was on."""
        g = self.ground["mass_kg"]
        g[:] = mass_kg
        if load is not None and load.on_s is not None:
            g[load.on_step:load.off_step if load.off_s is not None else len(g)] += load.kg

    def cut(self, n: int) -> dict:
        """The first ``n`` rows (a walk that stopped early)."""
        return {k: (v[:n] if isinstance(v, np.ndarray) else v) for k, v in self.ground.items()}


class CourseLoad:
    """A course's load in time: ``kg`` added to the body's mass at control step ``on_step`` and taken off (the
    body's own mass restored exactly) at ``off_step``; MuJoCo's dynamics read ``body_mass`` at every step."""

    def __init__(self, env, course, duration_s: float, dt_s: float):
        base = env.unwrapped
        self._masses = base.model.body_mass
        self._body = mujoco.mj_name2id(base.model, mujoco.mjtObj.mjOBJ_BODY, env.robot.body)
        self.kg = course.course.load_body_masses * base.scpg_unloaded_mass_kg
        self.on_step = int(round(duration_s * course.course.load_on_fraction / dt_s))
        self.off_step = int(round(duration_s * course.course.load_off_fraction / dt_s))
        self._own = float(self._masses[self._body])
        self.on_s = self.off_s = None
        self._dt = dt_s

    def step(self, k: int) -> None:
        if k == self.on_step and self.kg:
            self._masses[self._body] = self._own + self.kg
            self.on_s = k * self._dt
        elif k == self.off_step and self.on_s is not None:
            self.restore()
            self.off_s = k * self._dt

    def restore(self) -> None:
        """The body's own mass again (a walk that stops under the load reports the robot without it)."""
        self._masses[self._body] = self._own


class FallHandler:
    """After a fall: count it, put the robot back (the network keeps running) and keep x adding up. On a course
    (``in_place``) it is put back where it fell (:meth:`~scpg.robot.simulation.env.SCPGWrapper.put_back_at`), not at
    the start."""

    def __init__(self, env, seed: int, in_place: bool = False):
        self.env, self.seed, self.falls = env, seed, 0
        self.x_start = float(env.body_position()[0])
        self.x_offset = 0.0
        self.in_place = in_place

    def x_m(self) -> float:
        """The body's x along the whole walk, m from the start."""
        return float(self.env.body_position()[0]) + self.x_offset - self.x_start

    def fell(self) -> None:
        self.falls += 1
        here = self.env.body_position()
        self.x_offset += float(here[0])
        self.env.reset(seed=self.seed + self.falls, options={"keep_network": True})
        if self.in_place:
            self.env.put_back_at(float(here[0]), float(here[1]))
        self.x_offset -= float(self.env.body_position()[0])


def walk_memory_bytes(plan: WalkPlan, n_steps: int, n_legs: int, n_cells: int, time_scale: float) -> float:
    """What a walk holds until it ends (bytes): its traces and MuJoCo states, the network's spikes (at the recording
    bound of :data:`scpg.instantiation.RECORDING_RATE_BOUND_HZ`, 16 bytes each while kept) and the video frames."""
    from scpg.instantiation import RECORDING_RATE_BOUND_HZ

    traces = n_steps * 8 * (17 + 13 * n_legs)      # scalars, and per leg up to three joints measured and targeted
    traces += n_steps * 8 * (13 + 15 * n_legs)     # StateRecorder: a free joint, and per leg three joints + a wrench
    traces += n_steps * (8 * 4 + 1 + 3 * n_legs)     # GroundRecorder: position, mass, a flag per body
    spikes = n_cells * RECORDING_RATE_BOUND_HZ * plan.duration_s / time_scale * 16
    cam = plan.camera
    frames = 0.0 if cam is None else plan.duration_s * cam.fps * cam.width * cam.height * 3
    return traces + spikes + frames


def check_walk_memory(plan: WalkPlan, env) -> None:
    """Refuse, before it starts, a walk whose recording would not fit in memory (the limit in the message)."""
    from scpg.model.connectivity import memory_limit_bytes

    ctrl = env.controller
    n = max(1, int(round(plan.duration_s / env.dt)))
    need = walk_memory_bytes(plan, n, len(env.robot.legs), sum(p.size for p in ctrl.network.populations),
                             ctrl.timing.time_scale)
    limit = memory_limit_bytes()
    if need > limit:
        video = plan.camera is not None
        raise ConfigError(f"duration_s = {plan.duration_s:g} would hold about {need / 2**30:.3g} GiB of traces, "
                          f"{'spikes and video frames' if video else 'and spikes'}; allowed: at most {limit / 2**30:.3g} "
                          "GiB (80 % of the available memory, or SCPG_MEMORY_LIMIT_GB): a shorter walk"
                          + (", or no video" if video else ""))


def walk(plan: WalkPlan | WalkConfig, progress: bool = False) -> Walk:
    """Run one closed-loop walk and return its recording (refused first if it would not fit in memory).

    ``plan``: the walk as a :class:`~scpg.robot.compose.WalkPlan`, or as the command line's flat
    :class:`~scpg.robot.config.WalkConfig` (whose :meth:`~scpg.robot.config.WalkConfig.plan` it walks, and which
    the summary then writes as its ``config``)."""
    config = plan if isinstance(plan, WalkConfig) else None
    if isinstance(plan, WalkConfig):
        plan = plan.plan()
    env = make_robot_env(plan.body, plan.world, plan.controller, plan.camera, physics=plan.physics)
    check_walk_memory(plan, env)
    ctrl, camera = env.controller, plan.camera
    course = env.course
    heading = plan.start.heading_deg
    if course is not None and heading is None and not plan.start.turn and plan.start.speed > 0 and not env.robot.planar:
        heading = course.course.heading_deg           # the course's lane, held by steering (None: not steered)
    env.set_command(plan.start.speed, plan.start.turn, heading)
    schedule = list(parse_commands(plan.schedule))
    dt = env.dt
    n = max(1, int(round(plan.duration_s / dt)))
    recorder = TraceRecorder(n, len(env.robot.legs), len(env.robot.joint_names))
    tr = recorder.traces
    states = StateRecorder(n, env)
    ground = GroundRecorder(n, env)
    load = CourseLoad(env, course, plan.duration_s, dt) if course is not None else None
    left = None
    env.reset(seed=plan.seed)
    falls = FallHandler(env, plan.seed, in_place=course is not None)
    frames, next_frame = [], 0.0
    if camera is not None:                # frame 0; also opens the GL context before the clock starts
        frames.append(env.render())
        next_frame = 1.0 / camera.fps
    ctrl.warm_up()
    pacer = Pacer(dt) if plan.pacing.realtime else None
    compute = 0.0
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=n, unit="step", desc=f"{plan.body.model} walk", leave=False)
    t_wall = time.perf_counter()
    if pacer is not None:
        pacer.t0 = t_wall
    gaits = [(0.0, ctrl.gait)]
    fall_steps: list[int] = []
    stood_at = None
    steps = n
    for k in range(n):
        t_step = time.perf_counter()
        if load is not None:
            load.step(k)
        while schedule and schedule[0][0] <= k * dt + 1e-9:
            fields_ = schedule.pop(0)[1]
            if "gait" in fields_:
                env.set_gait(fields_["gait"])
                gaits.append((k * dt, fields_["gait"]))
            if fields_.keys() - {"gait"}:
                env.steering.apply(fields_)
                env.set_command()
        terminated = env.advance()
        recorder.record(k, (k + 1) * dt, falls.x_m(), env)
        states.record(k)
        ground.record(k)
        if camera is not None and tr["t_s"][k] >= next_frame:
            frames.append(env.render())
            next_frame += 1.0 / camera.fps
        if course is not None:
            x, y = ground.ground["xyz_m"][k, :2]
            left = course.left_by(float(x), float(y))
            if left is not None:              # off the course (or past its end): the walk stops here
                steps = k + 1
                break
        if terminated:
            falls.fell()
            fall_steps.append(k)
            recent = [j for j in fall_steps if (k - j) * dt < FALL_GUARD_WINDOW_S]
            if plan.fall_guard == "stand" and stood_at is None and len(recent) >= FALL_GUARD_FALLS:
                stood_at = (k + 1) * dt          # it keeps falling: stand, every foot down, and stay standing
                schedule.clear()
                env.steering.heading_deg = None
                env.set_command(speed=0.0)
        if pacer is not None:
            compute = max(compute, time.perf_counter() - t_step)   # this step's own work, to tell it from OS stalls
            pacer.wait(tr["t_s"][k])
        if bar is not None and k % 200 == 0:
            bar.update(min(200, n - k))
    loop_wall = time.perf_counter() - t_wall
    if bar is not None:
        bar.close()
    if load is not None:
        load.restore()
    ground.masses(env.mass_kg, load)
    env.close()
    missed = (pacer.missed, pacer.max_lateness_s, pacer.missed_at_s) if pacer is not None else (0, 0.0, [])
    course_run = None
    if left in ("side", "back"):
        x, y = ground.ground["xyz_m"][steps - 1, :2]
        warnings.warn(f"course {course.course.name}: the {plan.body.model} left it by its {left} at {steps * dt:.2f} s "
                      f"(x {x:.2f} m, y {y:.2f} m); the walk stops there (summary: course.left_at_s)", stacklevel=2)
    if course is not None:
        course_run = {"left_at_s": steps * dt if left is not None else None, "left_by": left, "load_kg": load.kg,
                      "load_on_s": load.on_s, "load_off_s": load.off_s, "heading_deg": heading}
    if steps < n:                         # a walk that stopped early: its records end where it did
        tr = {key: v[:steps] for key, v in tr.items()}
        states.state = {key: v[:steps] for key, v in states.state.items()}
    return Walk(config=config, plan=plan, traces=tr, network_result=ctrl.result(),
                leg_names=tuple(l.name for l in env.robot.legs), groups=ctrl.groups,
                time_scale=ctrl.timing.time_scale, falls=falls.falls, distance_m=float(tr["x_m"][-1]),
                loop_wall_s=loop_wall, frames=frames, missed_deadlines=missed[0], max_lateness_ms=missed[1] * 1000.0,
                max_step_compute_ms=compute * 1000.0, missed_at_s=missed[2], lockups=list(ctrl.lockups),
                mass_kg=env.mass_kg, gaits=gaits, fall_steps=fall_steps,
                reflex_counts=ctrl.reflexes.counts.to_json() if ctrl.reflexes is not None else None,
                stood_at_s=stood_at, state=states.state, ground=ground.cut(steps), course=course_run)
