"""What a robot's MJCF must hold for the sCPG to drive it, checked when the robot is built, and ``scpg robot-check``.

The contract (docs/robots.md, "Adding a robot"), each breach one line that names the file, the
joint or geom, and what is allowed:

* the model file exists and compiles;
* the root joint is a free joint (a planar robot, ``planar=True``: slide and hinge joints on a boom);
* the spec's ``body`` is a body of the model, and the floor is a geom named ``floor``;
* every driven joint (``RobotSpec.joint_names``) is a hinge joint, driven by exactly one actuator with a
  joint transmission (``<motor joint="..."/>``), whose ``ctrl`` is torque / gear (N m at gear 1) within a
  limited ``ctrlrange``;
* every foot geom (``Leg.foot_geom``) is a geom of the model;
* a camera named ``track`` exists for the videos (a warning-free walk needs none).

:func:`robot_check` then measures what a spec must state about its joints: it moves each driven joint
of the model's reference pose and reports where each foot goes in the body's frame (forward and up),
stands the robot on its spec's neutral stance under its PD gains and reports the sag, and suggests the
spec's ``hip_direction``/``lift_direction`` and a starting ``time_scale``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from scpg.errors import ConfigError
from scpg.robot.simulation.headless import mujoco
from scpg.robot.specs import RobotSpec

#: Joint angle each joint is moved by to read a foot's direction, rad.
PROBE_RAD = 0.05
#: Robot s the stand test holds the neutral stance, and the sag (m) below which it passes.
STAND_S = 1.5
#: Step frequency (Hz) of the project robots relative to the pendulum frequency of their legs,
#: sqrt(g / L) / 2 pi (dynamic similarity, Alexander): the geometric mean over quadruped, hexapod and biped
#: (``scpg robot-check`` on each prints its own ratio; docs/robots.md).
STEP_TO_PENDULUM = 2.45
#: The paper preset's CPG frequency at mid sensor range, Hz of network time (docs/model.md).
CPG_MID_HZ = 12.0


def _name(m, kind, i: int) -> str:
    return mujoco.mj_id2name(m, kind, i) or f"#{i}"


def check_model_file(spec: RobotSpec) -> str:
    """The path of a spec's MJCF, refused in one line naming it where it is not a file."""
    path = spec.model_path()
    if not Path(path).is_file():
        raise ConfigError(f"robot {spec.name!r}: model_file = {path!r} does not exist; allowed: an MJCF file "
                          "(absolute, or a name in scpg's robot/simulation/assets)")
    return path


def load_model(spec: RobotSpec):
    """The compiled MjModel of a spec's MJCF; a missing or broken file is one line naming it."""
    path = check_model_file(spec)
    try:
        return mujoco.MjModel.from_xml_path(path)
    except ValueError as err:                     # MuJoCo's own parse or compile error, with its line
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ConfigError(f"robot {spec.name!r}: model_file = {path!r} does not compile: {first}") from None


def check_contract(spec: RobotSpec, m) -> None:
    """Refuse, in one line, a model that breaks the contract of the module docstring (``m``: its MjModel)."""
    where = f"robot {spec.name!r} ({Path(spec.model_path()).name})"
    J, B, G = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_GEOM
    if m.njnt == 0:
        raise ConfigError(f"{where}: the model has no joints; allowed: a free root joint, then the legs' hinges")
    root = int(m.jnt_type[0])
    if spec.planar:
        if root not in (int(mujoco.mjtJoint.mjJNT_SLIDE), int(mujoco.mjtJoint.mjJNT_HINGE)):
            raise ConfigError(f"{where}: root joint {_name(m, J, 0)!r} is not a slide; allowed with planar=True: "
                              "slide joints x and z and a hinge on a boom")
    elif root != int(mujoco.mjtJoint.mjJNT_FREE):
        raise ConfigError(f"{where}: root joint {_name(m, J, 0)!r} is not a free joint; allowed: <freejoint/> on "
                          "the body (or planar=True for a robot on a boom)")
    if mujoco.mj_name2id(m, B, spec.body) < 0:
        bodies = [_name(m, B, i) for i in range(1, min(m.nbody, 6))]
        raise ConfigError(f"{where}: body = {spec.body!r} is not a body of the model; allowed: e.g. "
                          f"{', '.join(map(repr, bodies))}")
    if spec.gym_id is None and mujoco.mj_name2id(m, G, "floor") < 0:
        raise ConfigError(f"{where}: no geom named 'floor'; allowed: a plane geom name=\"floor\" (the rough floor, "
                          "friction and slope act on it)")
    actuators: dict[int, list[int]] = {}
    for a in range(m.nu):
        if int(m.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT):
            actuators.setdefault(int(m.actuator_trnid[a, 0]), []).append(a)
    hinge = int(mujoco.mjtJoint.mjJNT_HINGE)
    for joint in spec.joint_names:
        j = mujoco.mj_name2id(m, J, joint)
        if j < 0:
            known = [_name(m, J, i) for i in range(m.njnt) if int(m.jnt_type[i]) == hinge]
            raise ConfigError(f"{where}: joint = {joint!r} is not a joint of the model; allowed: "
                              f"{', '.join(map(repr, known)) or 'none (the model has no hinge joints)'}")
        if int(m.jnt_type[j]) != hinge:
            raise ConfigError(f"{where}: joint = {joint!r} is not a hinge; allowed: hinge joints (type=\"hinge\")")
        drives = actuators.get(j, [])
        if len(drives) != 1:
            other = [a for a in range(m.nu) if int(m.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT)]
            hint = (f" (actuator {_name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, other[0])!r} drives through a "
                    "tendon or site)" if other and not drives else "")
            raise ConfigError(f"{where}: joint = {joint!r} is driven by {len(drives)} joint actuators{hint}; "
                              f"allowed: exactly one <motor joint=\"{joint}\"/>")
        a = drives[0]
        if not m.actuator_ctrllimited[a] or m.actuator_gear[a, 0] <= 0:
            raise ConfigError(f"{where}: the actuator of joint {joint!r} needs ctrllimited=\"true\", a ctrlrange "
                              "and gear > 0; allowed: <motor joint=... gear=\"G\" ctrlrange=\"-u u\"/> (ctrl = N m / G)")
    for leg in spec.legs:
        if mujoco.mj_name2id(m, G, leg.foot_geom) < 0:
            raise ConfigError(f"{where}: foot_geom = {leg.foot_geom!r} (leg {leg.name}) is not a geom of the model; "
                              "allowed: the geom at the end of the leg that touches the floor")


def _foot_points(m, d, spec: RobotSpec, body: int, feet: list[int]) -> np.ndarray:
    """Each foot geom's centre in the body's frame (x forward, z up), m."""
    mujoco.mj_kinematics(m, d)
    R, p = d.xmat[body].reshape(3, 3), d.xpos[body]
    return np.array([R.T @ (d.geom_xpos[g] - p) for g in feet])


def joint_directions(spec: RobotSpec, m) -> list[dict]:
    """Per leg, where a small move of each of its joints takes the foot (body frame, m/rad, from the
    model's reference pose), and the signs that follow: ``hip_direction`` moves the foot forward;
    ``lift_direction`` raises it (a leg driven by :class:`~scpg.robot.control.gait.LegIK` folds its knee
    backwards: the sign that moves the foot back)."""
    d = mujoco.MjData(m)
    J, G = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_GEOM
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, spec.body)
    feet = [mujoco.mj_name2id(m, G, leg.foot_geom) for leg in spec.legs]
    ik = spec.gait_parameters.leg_ik is not None
    out = []
    for k, leg in enumerate(spec.legs):
        row = {"leg": leg.name}
        for role, joint in (("hip", leg.hip_joint), ("lift", leg.lift_joint)):
            adr = m.jnt_qposadr[mujoco.mj_name2id(m, J, joint)]
            moved = []
            for sign in (1.0, -1.0):
                d.qpos[:] = m.qpos0
                d.qpos[adr] += sign * PROBE_RAD
                moved.append(_foot_points(m, d, spec, body, feet)[k])
            d.qpos[:] = m.qpos0
            rest = _foot_points(m, d, spec, body, feet)[k]
            slope = (moved[0] - moved[1]) / (2.0 * PROBE_RAD)              # d(foot)/d(angle), m/rad
            rise = (moved[0][2] - rest[2], moved[1][2] - rest[2])         # up at +PROBE and at -PROBE, m
            row[f"{role}_forward_m_per_rad"] = float(slope[0])
            row[f"{role}_up_m_per_rad"] = float(slope[2])
            if role == "hip":
                row["hip_direction"] = 1.0 if slope[0] >= 0 else -1.0
            elif ik:
                row["lift_direction"] = -1.0 if slope[0] >= 0 else 1.0       # the knee folds the shank back
            else:
                row["lift_direction"] = 1.0 if (abs(slope[2]) > 1e-4 and slope[2] > 0) or \
                    (abs(slope[2]) <= 1e-4 and rise[0] >= rise[1]) else -1.0
        row["stated"] = {"hip_direction": float(leg.hip_direction), "lift_direction": float(leg.lift_direction)}
        row["agrees"] = (row["hip_direction"] == leg.hip_direction and row["lift_direction"] == leg.lift_direction)
        out.append(row)
    return out


def stand_test(spec: RobotSpec, seconds: float = STAND_S) -> dict:
    """Hold the spec's neutral stance (drive 0, every foot down) under its PD gains for ``seconds`` of robot
    time from the reset pose: the body's height at the start and the end (m), the sag, whether it fell, and
    how many feet touch the floor at the end."""
    from scpg.robot.compose import Body, ControllerConfig, World
    from scpg.robot.simulation.env import make_robot_env

    env = make_robot_env(Body(model=spec.name), World(), ControllerConfig(guard=None, keep_spikes=False), None)
    try:
        env.reset(seed=0)
        env.set_command(speed=0.0)
        env.controller.drive.left = env.controller.drive.right = 0.0     # stand at once, no ramp
        z0 = float(env.body_position()[2])
        fell = False
        for _ in range(max(1, int(round(seconds / env.dt)))):
            fell = env.advance() or fell
        z1 = float(env.body_position()[2])
        touching = int(np.count_nonzero(env.foot_forces > 1e-3))
    finally:
        env.close()
    return {"height_start_m": z0, "height_end_m": z1, "sag_m": z0 - z1, "fell": bool(fell),
            "feet_on_floor": touching, "legs": len(spec.legs)}


def suggested_time_scale(spec: RobotSpec, m) -> dict:
    """A starting ``time_scale`` (robot s per network s) by dynamic similarity: the step frequency that the
    project robots keep relative to their legs' pendulum frequency (:data:`STEP_TO_PENDULUM`), at the
    paper preset's mid-range CPG frequency (:data:`CPG_MID_HZ`; a step is half a cycle of A and B)."""
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    J, G = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_GEOM
    lengths = []
    for leg in spec.legs:
        j = mujoco.mj_name2id(m, J, leg.hip_joint)
        hip = d.xanchor[j]
        lengths.append(float(np.linalg.norm(d.geom_xpos[mujoco.mj_name2id(m, G, leg.foot_geom)] - hip)))
    leg_m = float(np.median(lengths))
    pendulum_hz = math.sqrt(9.81 / leg_m) / (2.0 * math.pi)
    step_hz = STEP_TO_PENDULUM * pendulum_hz
    stated_step_hz = CPG_MID_HZ / 2.0 / spec.time_scale
    return {"leg_length_m": leg_m, "pendulum_hz": pendulum_hz, "suggested": CPG_MID_HZ / 2.0 / step_hz,
            "stated": spec.time_scale, "stated_step_to_pendulum": stated_step_hz / pendulum_hz}


def robot_check(spec: RobotSpec, stand: bool = True) -> dict:
    """The whole check of one robot: the contract, each foot's directions, the stand and the time scale."""
    m = load_model(spec)
    check_contract(spec, m)
    report = {"model": spec.name, "model_file": spec.model_path(), "joints": list(spec.joint_names),
              "legs": joint_directions(spec, m), "time_scale": suggested_time_scale(spec, m)}
    report["signs_agree"] = all(row["agrees"] for row in report["legs"])
    if stand:
        report["stand"] = stand_test(spec)
    return report


def format_report(r: dict) -> str:
    """``scpg robot-check``'s text: one line per leg, the stand, the time scale, what to change."""
    lines = [f"{r['model']}: {r['model_file']}", f"driven joints: {', '.join(r['joints'])}",
             "leg   hip: forward, up (m/rad)   lift: forward, up (m/rad)   hip_direction  lift_direction"]
    for row in r["legs"]:
        st = row["stated"]
        mark = "" if row["agrees"] else "   <- the spec says " + f"{st['hip_direction']:+g}, {st['lift_direction']:+g}"
        lines.append(f"{row['leg']:<5} {row['hip_forward_m_per_rad']:+.3f}, {row['hip_up_m_per_rad']:+.3f}"
                     f"{'':15}{row['lift_forward_m_per_rad']:+.3f}, {row['lift_up_m_per_rad']:+.3f}"
                     f"{'':16}{row['hip_direction']:+g}{'':13}{row['lift_direction']:+g}{mark}")
    t = r["time_scale"]
    lines.append(f"time_scale: stated {t['stated']:g}, suggested {t['suggested']:.2g} (leg {t['leg_length_m']:.3f} m, "
                 f"pendulum {t['pendulum_hz']:.2f} Hz; the stated one steps at {t['stated_step_to_pendulum']:.2f}x it)")
    if "stand" in r:
        s = r["stand"]
        lines.append(f"stand: body {s['height_start_m']:.3f} -> {s['height_end_m']:.3f} m (sag {100 * s['sag_m']:.1f} cm), "
                     f"{s['feet_on_floor']} of {s['legs']} feet on the floor, {'FELL' if s['fell'] else 'no fall'}")
    lines.append("signs: the spec's agree with the model" if r["signs_agree"] else
                 "signs: set the marked legs' hip_direction / lift_direction to the measured ones")
    return "\n".join(lines)
