"""What a walk is judged by: its summary (gait, path, network, falls and what followed them).

:func:`summarize_walk` turns a :class:`~scpg.robot.simulation.run.Walk` into ``summary.json``'s
measures; nothing here runs MuJoCo or writes a file.
"""

from __future__ import annotations

import math

import numpy as np

from scpg.analysis.bursts import RhythmCriteria, burst_frequency_hz, switch_frequency_hz
from scpg.analysis.summary import json_safe, population_bursts, summarize
from scpg.model.network import HALF_CENTRE
from scpg.robot.compose import course_layout
from scpg.robot.control.pattern import parse_commands
from scpg.robot.simulation.gait_quality import gait_quality, path_quality, true_runs
from scpg.robot.simulation.run import Walk
from scpg.robot.specs import ROBOTS

#: Network transient excluded from the whole-run CPG frequency, ms of network time.
TRANSIENT_MS = 300.0

#: After a fall the robot has *recovered* when it moves this far (m, horizontally) within RECOVERY_S without falling again.
RECOVERY_M = 0.1
RECOVERY_S = 3.0

#: The ground rule (:func:`ground_fall_events`): a fall is a geom of the body other than a foot resting on the floor
#: for more than GROUND_REST_S (s; contact gaps under GROUND_GAP_S s are bounces within one rest), or roll or pitch
#: past GROUND_TILT_DEG; it ends once the body has been off the floor and within the tilt for GROUND_CLEAR_S (s), or
#: at a reset.
GROUND_REST_S = 0.2
GROUND_GAP_S = 0.05
GROUND_TILT_DEG = 45.0
GROUND_CLEAR_S = 0.5
#: A jam (:func:`jam_events`): the feet's total force above JAM_BODY_WEIGHTS times the robot's weight (its mass at
#: that step, payload and a course's load included) for more than JAM_S (s): a foot stuck in the floor.
JAM_BODY_WEIGHTS = 5.0
JAM_S = 0.5
#: Standard gravity (m/s^2), as the cost of transport takes it.
G = 9.81


def _split(runs: list[tuple[int, int]], cuts: set[int]) -> list[tuple[int, int]]:
    """``runs`` cut at every index of ``cuts`` inside one (a reset starts a new run)."""
    out = []
    for a, b in runs:
        inner = sorted(c for c in cuts if a < c < b)
        out += list(zip([a, *inner], [*inner, b]))
    return out


def ground_fall_events(on_floor: np.ndarray, roll_rad: np.ndarray, pitch_rad: np.ndarray, dt_s: float,
                       resets: tuple[int, ...] = (), bodies: tuple[str, ...] = ()) -> list[dict]:
    """The falls of the ground rule: ``on_floor`` (per control step, a flag per body, or one flag: a geom other
    than a foot touching the floor), the body's roll and pitch (rad), the control period (s) and the steps after
    which the walk reset the robot (``resets``). Each event: the step it is counted at (``step``: the rest's
    :data:`GROUND_REST_S` reached, or the tilt passing :data:`GROUND_TILT_DEG`), its ``duration_s``, its
    ``cause`` (``rest``, ``tilt`` or ``rest+tilt``), the ``bodies`` that rested on the floor, and ``reset``: whether
    the reset rule put the robot back within it (or within :data:`GROUND_CLEAR_S` after)."""
    flags = np.asarray(on_floor, dtype=bool)
    flags = flags[:, None] if flags.ndim == 1 else flags
    touching = flags.any(axis=1)
    n = len(touching)
    cuts = {k + 1 for k in resets if 0 <= k + 1 < n}
    rest = touching.copy()
    for a, b in _split(true_runs(~rest), cuts):     # short gaps inside one rest are bounces
        if a > 0 and b < n and (b - a) * dt_s < GROUND_GAP_S and a not in cuts and b not in cuts:
            rest[a:b] = True
    need = int(math.ceil(GROUND_REST_S / dt_s - 1e-9)) + 1      # more than GROUND_REST_S on the floor
    by_rest = np.zeros(n, dtype=bool)
    for a, b in _split(true_runs(rest), cuts):
        if b - a >= need:
            by_rest[a + need - 1:b] = True
    by_tilt = np.maximum(np.abs(np.asarray(roll_rad)), np.abs(np.asarray(pitch_rad))) > math.radians(GROUND_TILT_DEG)
    down = by_rest | by_tilt
    clear = int(round(GROUND_CLEAR_S / dt_s))
    merged: list[list[int]] = []
    for a, b in _split(true_runs(down), cuts):
        if merged and a - merged[-1][1] < clear and not any(merged[-1][1] <= c <= a for c in cuts):
            merged[-1][1] = b
        else:
            merged.append([a, b])
    events = []
    for a, b in merged:
        causes = [c for c, m in (("rest", by_rest), ("tilt", by_tilt)) if m[a:b].any()]
        lo = a - need + 1 if by_rest[a] else a
        names = [bodies[j] if j < len(bodies) else str(j) for j in np.flatnonzero(flags[max(0, lo):b].any(axis=0))]
        events.append({"step": a, "duration_s": (b - a) * dt_s, "cause": "+".join(causes), "bodies": names,
                       "reset": any(a <= k < b + clear for k in resets)})
    return events


def jam_events(foot_force_n: np.ndarray, weight_n, dt_s: float, leg_names: tuple[str, ...]) -> list[dict]:
    """The jams: runs of more than :data:`JAM_S` with the feet's total force (N; ``foot_force_n``: per step, per
    leg) above :data:`JAM_BODY_WEIGHTS` x ``weight_n`` (N, the robot's weight: a number, or one per step). Each:
    ``step`` (its start), ``duration_s``, ``leg`` (the leg carrying the most force over it), the peak total force
    (N) and that peak in body weights."""
    force = np.asarray(foot_force_n, dtype=float)
    total = force.sum(axis=1)
    weight = np.broadcast_to(np.asarray(weight_n, dtype=float), total.shape)
    need = int(math.floor(JAM_S / dt_s + 1e-9)) + 1                # more than JAM_S
    out = []
    for a, b in true_runs(total > JAM_BODY_WEIGHTS * weight):
        if b - a >= need:
            k = a + int(np.argmax(total[a:b]))
            out.append({"step": a, "duration_s": (b - a) * dt_s, "leg": leg_names[int(np.argmax(force[a:b].mean(0)))],
                        "peak_total_foot_force_n": float(total[k]), "peak_body_weights": float(total[k] / weight[k])})
    return out


def _ground(w: Walk) -> dict:
    """The walk's :class:`~scpg.robot.simulation.run.GroundRecorder` rows, or what the traces give of them (a walk
    recorded without it: no body flags, the traces' position and the final mass)."""
    if w.ground:
        return w.ground
    n = len(w.traces["t_s"])
    return {"on_floor": np.zeros((n, 0), dtype=bool), "bodies": (), "mass_kg": np.full(n, w.mass_kg),
            "xyz_m": np.stack([w.traces["x_m"], w.traces["y_m"], w.traces["z_m"]], axis=1)}


def falls_detail(w: Walk, events: list[dict] | None = None) -> dict:
    """Falls counted two ways, and a planar robot's sags (docs/robots.md, "Falls, jams and sags").

    ``reset_rule``: the walk's own rule, which puts the robot back (``falls``; by its height over the floor, or by
    its tilt); this is the count every verdict, study and target uses. ``ground_rule``: :func:`ground_fall_events`,
    measured only (it never resets the robot), with the time the body spent on the floor. ``sags`` (a planar robot,
    which its boom holds upright): the reset rule's falls by height, its knees sagging below the fall height."""
    tr, g = w.traces, _ground(w)
    t = tr["t_s"]
    dt = float(t[1] - t[0]) if len(t) > 1 else float(t[0]) if len(t) else 1.0
    spec = ROBOTS[w.plan.body.model]
    layout = course_layout(w.plan.world.course, spec.name) if w.plan.world.course is not None else None
    floor = layout.height_m(g["xyz_m"][:, 0]) if layout is not None else np.zeros(len(t))
    height = g["xyz_m"][:, 2] - floor
    by_height = [k for k in w.fall_steps if height[k] < spec.min_height_m]
    if events is None:
        events = ground_fall_events(g["on_floor"], tr["roll_rad"], tr["pitch_rad"], dt, tuple(w.fall_steps),
                                    tuple(g["bodies"]))
    on = g["on_floor"]
    duration = len(t) * dt
    touching = on.any(axis=1) if on.shape[1] else np.zeros(len(t), dtype=bool)
    detail = {
        "verdict_uses": "falls (the reset rule)",
        "reset_rule": {"falls": w.falls, "t_s": [float(t[k]) for k in w.fall_steps], "by_height": len(by_height),
                       "by_tilt": len(w.fall_steps) - len(by_height), "min_height_m": spec.min_height_m,
                       "min_upright": spec.min_upright},
        "ground_rule": {"falls": len(events), "t_s": [float(t[e["step"]]) for e in events],
                        "missed_by_reset_rule": sum(not e["reset"] for e in events),
                        "rest_s": GROUND_REST_S, "tilt_deg": GROUND_TILT_DEG,
                        "body_on_floor_s": float(np.count_nonzero(touching) * dt),
                        "body_on_floor_fraction": float(np.mean(touching)) if len(t) else 0.0,
                        "on_floor_s": {b: float(np.count_nonzero(on[:, j]) * dt) for j, b in enumerate(g["bodies"])
                                       if on[:, j].any()},
                        "events": [{**{k: v for k, v in e.items() if k != "step"}, "t_s": float(t[e["step"]])}
                                   for e in events]},
        "sags": None,
    }
    if spec.planar:
        detail["sags"] = {"sags": len(by_height), "t_s": [float(t[k]) for k in by_height],
                          "height_m": spec.min_height_m}
    detail["duration_s"] = duration
    return detail


def _continuous(xyz: np.ndarray, breaks) -> np.ndarray:
    """Foot positions with the jump of every reset (``breaks``: the first sample after one) taken out, so that a
    put-back is neither slip nor a step."""
    out = np.array(xyz, dtype=float, copy=True)
    for b in sorted(breaks):
        if 0 < b < len(out):
            out[b:] -= out[b] - out[b - 1]
    return out


def window_measures(w: Walk, a: int, b: int, bursts: dict, events: list[dict]) -> dict:
    """The walk's measures on control steps ``[a, b)``: time (s), falls of both rules, path speed (m/s), path cost
    of transport, the worst leg's slip over the path, the lowest foot's clearance (m; the median over its swings),
    the CPG frequency (Hz, network time: bursts of A and B per second, the core's detection), the mean FSR voltage
    (V), total foot force (N) and mass (kg)."""
    tr, g = w.traces, _ground(w)
    t = tr["t_s"]
    dt = float(t[1] - t[0]) if len(t) > 1 else float(t[0])
    out = {"t_in_s": float(a * dt), "t_out_s": float(b * dt), "time_s": float((b - a) * dt)}
    if b - a < 2:
        return {**out, "falls": 0, "ground_falls": 0, "path_speed_m_s": None, "path_cost_of_transport": None,
                "slip_fraction": None, "lowest_clearance_m": None, "cpg_frequency_hz": None,
                "mean_fsr_voltage_v": None, "mean_total_foot_force_n": None, "mass_kg": None}
    breaks = tuple(k + 1 - a for k in w.fall_steps if a < k + 1 < b)
    path = path_quality(tr["x_m"][a:b], tr["y_m"][a:b], tr["yaw_rad"][a:b], dt, breaks)
    mass = float(np.mean(g["mass_kg"][a:b]))
    sub = {"foot_force_n": tr["foot_force_n"][a:b], "foot_xyz_m": _continuous(tr["foot_xyz_m"][a:b], breaks),
           "x_m": tr["x_m"][a:b], "yaw_rad": tr["yaw_rad"][a:b], "power_w": tr["power_w"][a:b]}
    quality = gait_quality(sub, w.leg_names, mass, dt)
    length = path["path_length_m"]
    clear = [leg["clearance_m"] for leg in quality["legs"].values() if leg["clearance_m"] is not None]
    ts = w.time_scale
    start_ms, stop_ms = max(a * dt / ts * 1e3, TRANSIENT_MS), b * dt / ts * 1e3
    f = (sum(burst_frequency_hz(bursts[p], start_ms, stop_ms) for p in HALF_CENTRE)
         if all(p in bursts for p in HALF_CENTRE) and stop_ms > start_ms else None)
    return {**out, "falls": sum(a <= k < b for k in w.fall_steps), "ground_falls": sum(a <= e["step"] < b for e in events),
            "path_m": length, "path_speed_m_s": path["path_speed_m_s"],
            "path_cost_of_transport": quality["mechanical_energy_j"] / (mass * G * length) if length > 0.01 else None,
            "slip_fraction": (max(leg["slip_m"] for leg in quality["legs"].values()) / length
                              if length > 0.01 else None),
            "lowest_clearance_m": min(clear) if clear else None, "cpg_frequency_hz": f,
            "mean_fsr_voltage_v": float(np.mean(tr["fsr_voltage_v"][a:b])),
            "mean_total_foot_force_n": float(np.mean(tr["foot_force_n"][a:b].sum(axis=1))), "mass_kg": mass}


def course_summary(w: Walk, bursts: dict, events: list[dict]) -> dict | None:
    """A course walk's record (None without a course): the layout, where the walk left the course, the load, and
    per segment :func:`window_measures` on its split: from the step the body first reached the segment to the step
    it first reached the next (progress: the body's furthest x so far; a segment never reached has ``reached``
    False and no measures), and the same per load phase (before, with and after the load)."""
    if w.plan.world.course is None:
        return None
    layout = course_layout(w.plan.world.course, w.plan.body.model)
    g, t = _ground(w), w.traces["t_s"]
    n = len(t)
    dt = float(t[1] - t[0]) if n > 1 else float(t[0])
    progress = np.maximum.accumulate(np.maximum(g["xyz_m"][:, 0], 0.0))
    index = layout.segment_index(progress)
    run = w.course or {}
    segments = []
    for i, seg in enumerate(layout.segments):
        steps = np.flatnonzero(index == i)
        entry = {"name": seg["name"], "floor": seg["floor"], "x0_m": seg["x0_m"], "x1_m": seg["x1_m"],
                 "strides": seg["strides"], "reached": bool(len(steps))}
        if len(steps):
            entry.update(window_measures(w, int(steps[0]), int(steps[-1]) + 1, bursts, events))
            entry["finished"] = bool(index[-1] > i or run.get("left_by") == "end")
        segments.append(entry)
    on = int(round((run.get("load_on_s") or n * dt) / dt))
    off = int(round((run.get("load_off_s") or n * dt) / dt))
    phases = [{"phase": name, **window_measures(w, a, b, bursts, events)}
              for name, a, b in (("before", 0, min(on, n)), ("loaded", min(on, n), min(off, n)),
                                 ("after", min(off, n), n)) if b > a]
    return {"name": layout.course.name, "description": layout.course.description, "stride_m": layout.stride_m,
            "stride_source": layout.stride_source, "length_m": layout.end_m,
            "half_width_m": layout.course.half_width_m, "heading_deg": run.get("heading_deg"),
            "recommended_duration_s": layout.course.duration_s,
            "left_at_s": run.get("left_at_s"), "left_by": run.get("left_by"),
            "completed": bool(index[-1] == len(layout.segments) - 1) if n else False,
            "load": {"kg": run.get("load_kg"), "on_s": run.get("load_on_s"), "off_s": run.get("load_off_s")},
            "segments": segments, "load_phases": phases}


def fall_response(w: Walk) -> dict:
    """What followed each fall: the simulation puts the robot back on its feet (the network keeps running);
    ``recovered`` counts the falls after which it walked again (:data:`RECOVERY_M` within :data:`RECOVERY_S`
    with no other fall), ``t_s`` lists when each fall came; with ``fall_guard = "stand"``, ``stood_at_s`` is when
    the guard made it stand (None: it never did)."""
    t, x, y = w.traces["t_s"], w.traces["x_m"], w.traces["y_m"]
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    window = int(round(RECOVERY_S / dt))
    recovered = 0
    for i, k in enumerate(w.fall_steps):
        end = k + 1 + window
        if end >= len(t) or (i + 1 < len(w.fall_steps) and w.fall_steps[i + 1] < end):
            continue
        recovered += bool(np.hypot(x[end] - x[k + 1], y[end] - y[k + 1]) >= RECOVERY_M)
    return {"falls": len(w.fall_steps), "recovered": recovered, "action": "put back on its feet",
            "t_s": [float(t[k]) for k in w.fall_steps], "guard": w.plan.fall_guard, "stood_at_s": w.stood_at_s}


#: Around a reset after a fall the feet's heights are the put-back's, not the gait's: left out of the correlations
#: from this long before it to this long after (the drop onto the floor and the first steps), s.
RESET_LEFT_OUT_S = (0.05, 0.15)
#: A foot whose height varies less than this (standard deviation, m) does not step: its correlations are sway noise.
MIN_LIFT_SD_M = 0.001


def gait_correlations(w: Walk) -> dict[str, float | None]:
    """Mean correlation of the feet's heights within each leg group and across groups.

    The feet's heights (m, MuJoCo's world z) are what a leg's lift does, whatever joints make
    it (a hip-yaw leg's lift joint, or a sagittal leg's knee that also bends in stance). A
    positive value means "raised together". A working two-group gait has within > 0 > across.
    The first quarter (start-up) and the samples around each reset (:data:`RESET_LEFT_OUT_S`) are left out; a pair
    with a foot that does not lift (:data:`MIN_LIFT_SD_M`) does not count, and a mean over no pair is None.
    """
    t = w.traces["t_s"]
    n = len(t)
    dt = float(t[1] - t[0]) if n > 1 else 1.0
    keep = np.zeros(n, dtype=bool)
    keep[n // 4:] = True
    before, after = (int(round(s / dt)) for s in RESET_LEFT_OUT_S)
    for k in w.fall_steps:
        keep[max(0, k + 1 - before):k + 1 + after] = False
    z = w.traces["foot_xyz_m"][keep, :, 2]
    lifts = z.std(axis=0) >= MIN_LIFT_SD_M if len(z) > 1 else np.zeros(z.shape[1], dtype=bool)
    c = np.corrcoef(z.T) if lifts.any() else None
    within, across = [], []
    for i in range(len(w.groups)):
        for j in range(i + 1, len(w.groups)):
            if lifts[i] and lifts[j]:
                (within if w.groups[i] == w.groups[j] else across).append(c[i, j])
    return {"within_group": float(np.mean(within)) if within else None,
            "across_groups": float(np.mean(across)) if across else None}


#: A joint is at its peak when its torque is within this fraction of the actuator's stall torque.
AT_PEAK = 0.95


def joint_torques(w: Walk) -> dict | None:
    """Each joint group's torque against its actuator's ratings: RMS over the walk (N m, every joint of the group,
    and its worst joint) beside the continuous rating (published, or none), the peak (the stall torque), and
    how long any joint stays at its peak (within :data:`AT_PEAK` of it, s). From the actuator torques recorded
    each control step (``Walk.state["effort_nm"]``); None for a robot without published actuator limits."""
    spec = ROBOTS[w.plan.body.model]
    limits, effort = spec.actuators, w.state.get("effort_nm")
    if limits is None or effort is None or not len(effort):
        return None
    names = spec.joint_names
    roles = {"hip": [leg.hip_joint for leg in spec.legs], "lift": [leg.lift_joint for leg in spec.legs],
             "abduction": [leg.abduction_joint for leg in spec.legs if leg.abduction_joint is not None],
             "knee": [leg.knee_joint for leg in spec.legs if leg.knee_joint is not None]}
    tau = np.abs(np.asarray(effort, float))
    dt = float(w.traces["t_s"][0])
    peak, cont = limits.stall_torque_nm, limits.continuous_torque_nm
    groups = {}
    for role, joints in roles.items():
        if not joints:
            continue
        t = tau[:, [names.index(j) for j in joints]]
        rms_joint = np.sqrt(np.mean(t ** 2, axis=0))
        groups[role] = {"joints": joints, "rms_nm": float(np.sqrt(np.mean(t ** 2))),
                        "max_joint_rms_nm": float(rms_joint.max()), "max_nm": float(t.max()),
                        "rms_over_continuous": None if cont is None else float(rms_joint.max() / cont),
                        "at_peak_fraction": float(np.mean(t >= AT_PEAK * peak))}
    # the longest run of steps at the peak, any joint
    longest = max((b - a for column in (tau >= AT_PEAK * peak).T for a, b in true_runs(column)), default=0)
    return {"peak_nm": peak, "continuous_nm": cont, "continuous_source": limits.continuous_source,
            "source": limits.source, "groups": groups, "longest_at_peak_s": longest * dt,
            "over_continuous": None if cont is None else sorted(r for r, g in groups.items()
                                                                 if g["rms_over_continuous"] > 1.0)}


def summarize_walk(w: Walk, bursts: dict | None = None) -> dict:
    """Distance (m), mean speed (m/s), CPG frequency (Hz, network time), falls, sensor means, speed factor.

    ``bursts`` (:func:`~scpg.analysis.summary.population_bursts` of the network run) avoids detecting them again.
    """
    plan = w.plan
    model, ctrl, chain = plan.body.model, plan.controller, plan.controller.sensors
    bursts = bursts or population_bursts(w.network_result.spikes)
    net = summarize(w.network_result, TRANSIENT_MS, bursts=bursts)
    # A locked network (a tonic or silent half-centre, no A/B switch for max_gap_ms, or A and B bursting in
    # phase: alternation under 0.5) can still burst: its bursts per second are not a rhythm the legs follow.
    # Its frequency is then the rate of clean A/B switches, which is what moves the legs (about 0 for a
    # frozen walk); ``burst_frequency_hz`` keeps the count of bursts.
    rh, crit = net.rhythm, RhythmCriteria()
    locked = rh is not None and bool(rh.tonic or rh.silent or rh.longest_gap_ms > crit.max_gap_ms
                                     or rh.alternation < 0.5)
    f_cpg = (switch_frequency_hz(*(bursts[p] for p in HALF_CENTRE), TRANSIENT_MS, w.network_result.spikes.duration_ms)
             if locked else net.frequency_hz)
    duration = float(w.traces["t_s"][-1])
    start = len(w.traces["t_s"]) // 10
    dt = float(w.traces["t_s"][0])
    breaks = tuple(k + 1 for k in w.fall_steps)
    path = path_quality(w.traces["x_m"], w.traces["y_m"], w.traces["yaw_rad"], dt, breaks)
    # the gait from the first 10 % on, a reset's put-back taken out of the feet's travel (neither slip nor a step)
    quality = gait_quality({**w.traces, "foot_xyz_m": _continuous(w.traces["foot_xyz_m"], breaks)}, w.leg_names,
                           w.mass_kg, dt, start)
    # the path over the same samples, for the ratios of the gait's energy and slip to it
    measured = path_quality(w.traces["x_m"][start:], w.traces["y_m"][start:], w.traces["yaw_rad"][start:], dt,
                            tuple(b - start for b in breaks if b > start))["path_length_m"]
    stepped = any(leg["steps"] for leg in quality["legs"].values())
    ground = _ground(w)
    events = ground_fall_events(ground["on_floor"], w.traces["roll_rad"], w.traces["pitch_rad"], dt,
                                tuple(w.fall_steps), tuple(ground["bodies"]))
    detail = falls_detail(w, events)
    jams = jam_events(w.traces["foot_force_n"], ground["mass_kg"] * G, dt, w.leg_names)
    out = {
        "model": model, "robot": ROBOTS[model].notes, "seed": plan.seed, "duration_s": duration,
        "backend": ctrl.backend,
        "closed_loop": chain.open_loop_voltage_v is None, "open_loop_voltage_v": chain.open_loop_voltage_v,
        "payload_kg": plan.body.payload_kg, "friction": plan.world.friction, "slope_deg": plan.world.slope_deg,
        "roughness_m": plan.world.roughness_m,
        "gaits": [{"t_s": t, "gait": g} for t, g in w.gaits],
        "commands": {"speed": plan.start.speed, "turn": plan.start.turn, "heading_deg": plan.start.heading_deg,
                     "schedule": [{"t_s": t, **f} for t, f in parse_commands(plan.schedule)]},
        "distance_m": w.distance_m, "mean_speed_m_s": w.distance_m / duration,
        "lateral_drift_m": float(w.traces["y_m"][-1] - w.traces["y_m"][0]),
        # along the path, for turns and backward walks too (distance_m and mean_speed_m_s count +x only)
        **path,
        "falls": w.falls,
        # the worst leg's stance slip over the path walked (slip_fraction in gait_quality counts +x only)
        # (both over the gait's samples: the first 10 % left out)
        "path_slip_fraction": (max((l["slip_m"] for l in quality["legs"].values()), default=0.0) / measured
                               if measured > 0.01 else None),
        # the mechanical cost of transport over the path walked (cost_of_transport in gait_quality counts +x only)
        "path_cost_of_transport": (quality["mechanical_energy_j"] / (w.mass_kg * 9.81 * measured)
                                   if measured > 0.01 else None),
        "roll_p95_deg": float(np.degrees(np.percentile(np.abs(w.traces["roll_rad"][start:]), 95))),
        "pitch_p95_deg": float(np.degrees(np.percentile(np.abs(w.traces["pitch_rad"][start:]), 95))),
        "fall_response": fall_response(w),
        "reflexes": {"mode": ctrl.reflex_mode, **(w.reflex_counts or {})},
        # the spiking legs (--feedback): their stumbles are counted under "reflexes" (the response they drive)
        "feedback": ("none" if ctrl.leg_feedback is None else "spiking-load" if ctrl.leg_feedback.load
                     else "spiking-legs"),
        "actuators": getattr(ROBOTS[model].actuators, "source", None),
        "cpg_frequency_hz": f_cpg,
        "burst_frequency_hz": net.frequency_hz,
        # the CPG's strides in robot time, where a foot stepped (a standing robot has none, whatever the CPG does)
        "step_frequency_hz": (f_cpg / 2.0 / w.time_scale) if f_cpg and stepped else None,
        "alternation": net.alternation,
        "rhythm": net.rhythm.to_json() if net.rhythm else None,
        "lockups": w.lockups,
        "time_scale": w.time_scale, "sensor_rate_hz": chain.rate_hz,
        "mean_foot_force_n": float(np.mean(w.traces["foot_force_n"][start:])),
        "mean_total_foot_force_n": float(np.mean(w.traces["foot_force_n"][start:].sum(axis=1))),
        "peak_total_foot_force_n": float(np.max(w.traces["foot_force_n"][start:].sum(axis=1))),
        "mean_voltage_v": float(np.mean(w.traces["voltage_v"][start:])),
        "mean_fsr_voltage_v": float(np.mean(w.traces["fsr_voltage_v"][start:])),
        "sensor_conditioning": {"gain": chain.conditioning.gain, "offset_v": chain.conditioning.offset_v},
        "mean_ref_rate_hz": float(np.mean(w.traces["ref_rate_hz"][start:])),
        "gait": gait_correlations(w),
        "gait_quality": quality,
        "loop_wall_s": w.loop_wall_s,
        "real_time_factor": duration / w.loop_wall_s if w.loop_wall_s > 0 else None,
        "video": plan.camera is not None,
        # falls as a roboticist counts them, jams and sags (measured only: the walk resets on the rule of `falls`)
        "ground_falls": detail["ground_rule"]["falls"],
        "falls_detail": detail,
        "jammed": bool(jams),
        "jams": [{**{k: v for k, v in j.items() if k != "step"}, "t_s": float(w.traces["t_s"][j["step"]])}
                 for j in jams],
        "sags": detail["sags"]["sags"] if detail["sags"] is not None else None,
        "course": course_summary(w, bursts, events),
        "torque": joint_torques(w),
    }
    if plan.pacing.realtime:
        out["realtime"] = {"missed_deadlines": w.missed_deadlines, "max_lateness_ms": w.max_lateness_ms,
                           "max_step_compute_ms": w.max_step_compute_ms, "missed_at_s": w.missed_at_s}
    return json_safe(out)
