"""What a walk is judged by: its summary (gait, path, network, falls and what followed them).

:func:`summarize_walk` turns a :class:`~scpg.robot.simulation.run.Walk` into ``summary.json``'s
measures; nothing here runs MuJoCo or writes a file.
"""

from __future__ import annotations

import numpy as np

from scpg.analysis.bursts import RhythmCriteria, switch_frequency_hz
from scpg.analysis.summary import json_safe, population_bursts, summarize
from scpg.model.network import HALF_CENTRE
from scpg.robot.control.pattern import parse_commands
from scpg.robot.simulation.gait_quality import gait_quality, path_quality
from scpg.robot.simulation.run import Walk
from scpg.robot.specs import ROBOTS

#: Network transient excluded from the whole-run CPG frequency, ms of network time.
TRANSIENT_MS = 300.0

#: After a fall the robot has *recovered* when it moves this far (m, horizontally) within RECOVERY_S without falling again.
RECOVERY_M = 0.1
RECOVERY_S = 3.0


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


def gait_correlations(w: Walk) -> dict[str, float]:
    """Mean correlation of the feet's heights within each leg group and across groups.

    The feet's heights (m, MuJoCo's world z) are what a leg's lift does, whatever joints make
    it (a hip-yaw leg's lift joint, or a sagittal leg's knee that also bends in stance). A
    positive value means "raised together". A working two-group gait has within > 0 > across.
    """
    half = len(w.traces["t_s"]) // 4   # skip the first quarter: start-up
    c = np.corrcoef(w.traces["foot_xyz_m"][half:, :, 2].T)
    within, across = [], []
    for i in range(len(w.groups)):
        for j in range(i + 1, len(w.groups)):
            (within if w.groups[i] == w.groups[j] else across).append(c[i, j])
    return {"within_group": float(np.mean(within)) if within else float("nan"),
            "across_groups": float(np.mean(across))}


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
    path = path_quality(w.traces["x_m"], w.traces["y_m"], w.traces["yaw_rad"], float(w.traces["t_s"][0]),
                        tuple(k + 1 for k in w.fall_steps))
    quality = gait_quality(w.traces, w.leg_names, w.mass_kg, float(w.traces["t_s"][0]), start)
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
        "path_slip_fraction": (max((l["slip_m"] for l in quality["legs"].values()), default=0.0) / path["path_length_m"]
                               if path["path_length_m"] > 0.01 else None),
        # the mechanical cost of transport over the path walked (cost_of_transport in gait_quality counts +x only)
        "path_cost_of_transport": (quality["mechanical_energy_j"] / (w.mass_kg * 9.81 * path["path_length_m"])
                                   if path["path_length_m"] > 0.01 else None),
        "roll_p95_deg": float(np.degrees(np.percentile(np.abs(w.traces["roll_rad"][start:]), 95))),
        "pitch_p95_deg": float(np.degrees(np.percentile(np.abs(w.traces["pitch_rad"][start:]), 95))),
        "fall_response": fall_response(w),
        "reflexes": {"mode": ctrl.reflex_mode, **(w.reflex_counts or {})},
        "actuators": getattr(ROBOTS[model].actuators, "source", None),
        "cpg_frequency_hz": f_cpg,
        "burst_frequency_hz": net.frequency_hz,
        "step_frequency_hz": (f_cpg / 2.0 / w.time_scale) if f_cpg else None,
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
    }
    if plan.pacing.realtime:
        out["realtime"] = {"missed_deadlines": w.missed_deadlines, "max_lateness_ms": w.max_lateness_ms,
                           "max_step_compute_ms": w.max_step_compute_ms, "missed_at_s": w.missed_at_s}
    return json_safe(out)
