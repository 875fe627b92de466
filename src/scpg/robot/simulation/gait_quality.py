"""Gait quality from a walk's traces, as a roboticist reads it: per leg and for the whole robot.

Every function takes per-control-step traces (one row per step, ``dt_s`` apart) and returns
plain numbers. A foot is *in stance* when its contact force exceeds ``CONTACT_N``; an unloaded
spell shorter than ``MIN_SWING_S`` between two loaded ones is a force dip of a foot that stays
down (chatter), not a step, and counts as stance (a debounce: without it a foot that chatters
while it slides scores dozens of zero-height "swings" and a median clearance of 0).

Per leg (:func:`leg_quality`):

* ``duty_factor``: the fraction of time in stance;
* ``clearance_m``: the median over swings of the foot's highest point above its height at
  the last touch-down (the ground under it);
* ``slip_m``: the horizontal distance the foot travels while in stance (a planted foot: 0);
* ``stance_s`` and ``swing_s``: median durations of the stance and swing phases;
* ``steps``: the number of swing phases.

For the robot (:func:`robot_quality`): ``cost_of_transport`` (mechanical energy / (m g d)),
``heading_drift_deg`` (change of yaw), ``stall_time_s`` (the share of ``STALL_WINDOW_S`` windows whose
mean forward speed is under ``STALL_SPEED_M_S``, times the span: the whole span for a robot that never
moves) and ``slip_fraction`` (the largest leg's
stance slip over the distance walked).

Along the path (:func:`path_quality`), so that turns and backward walks are measured too:
``path_length_m`` (the body's horizontal path, its sway averaged out over ``PATH_SMOOTH_S``),
``distance_along_heading_m`` (the same steps projected on the body's heading: negative for a
backward walk), ``path_speed_m_s`` and ``yaw_rate_deg_s`` (heading change per second). A reset
after a fall breaks the path: the jump back to the start is not walked.
"""

from __future__ import annotations

import math

import numpy as np

#: A foot carries load (stance) above this contact force, N.
CONTACT_N = 0.5
#: An unloaded spell shorter than this between two stances is chatter, not a swing, s (the shortest real
#: swings here last 0.08-0.3 s; force dips of a planted foot last 1-3 control steps of 10 ms).
MIN_SWING_S = 0.04
#: Bumped whenever a measure of this module changes, so that a study's rows made before are not mixed in.
QUALITY_VERSION = 3
#: Forward speed (m/s) under which the robot counts as stalled, averaged over STALL_WINDOW_S.
STALL_SPEED_M_S = 0.02
STALL_WINDOW_S = 0.5
#: The body sways at the stride frequency (1-4 Hz here): the path is measured on its position averaged over this.
PATH_SMOOTH_S = 0.5


def true_runs(mask) -> list[tuple[int, int]]:
    """``(start, stop)`` of every run of True in a boolean array (Python ints)."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]]).astype(np.int8)
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def debounced_stance(loaded: np.ndarray, dt_s: float) -> np.ndarray:
    """``loaded`` (bool per sample) with every unloaded run shorter than :data:`MIN_SWING_S` that lies
    between two loaded runs set to stance; runs touching the window's edges are left as they are."""
    stance = np.array(loaded, dtype=bool)
    for a, b in true_runs(~stance):
        if a > 0 and b < len(stance) and (b - a) * dt_s < MIN_SWING_S:
            stance[a:b] = True
    return stance


def leg_quality(force_n: np.ndarray, foot_xyz_m: np.ndarray, dt_s: float) -> dict:
    """Duty factor, clearance, slip and phase timing of one leg (see the module docstring)."""
    stance = debounced_stance(np.asarray(force_n) > CONTACT_N, dt_s)
    xyz = np.asarray(foot_xyz_m, dtype=float)
    step_xy = np.linalg.norm(np.diff(xyz[:, :2], axis=0), axis=1)          # travel between samples
    both = stance[1:] & stance[:-1]                                         # in stance at both ends
    slip = float(np.sum(step_xy[both]))
    stances, swings = true_runs(stance), true_runs(~stance)
    clear = []
    for a, b in swings:
        if a == 0 or b == len(stance):      # a swing cut by the window's edge has no touch-down height
            continue
        ground = xyz[a - 1, 2]
        clear.append(float(np.max(xyz[a:b, 2]) - ground))
    dur = lambda runs: float(np.median([(b - a) * dt_s for a, b in runs])) if runs else None  # noqa: E731
    return {"duty_factor": float(np.mean(stance)) if len(stance) else None,
            "clearance_m": float(np.median(clear)) if clear else None,
            "slip_m": slip, "stance_s": dur(stances), "swing_s": dur(swings), "steps": len(clear)}


def contact_order(force_n: np.ndarray, offsets: np.ndarray, dt_s: float) -> dict:
    """How closely the legs lift off in the commanded order: per leg, the median over cycles of the circular
    error (cycle fractions, 0..0.5) between its lift-off's place in the reference leg's cycle (the reference:
    the leg of the smallest offset; a cycle: from one of its lift-offs to the next) and the offset the gait
    gives it; ``worst`` is the largest leg's. None where a leg has no lift-off inside two reference cycles."""
    force = np.asarray(force_n, dtype=float)
    lift_offs = []
    for i in range(force.shape[1]):
        stance = debounced_stance(force[:, i] > CONTACT_N, dt_s)
        lift_offs.append(np.flatnonzero(stance[:-1] & ~stance[1:]) + 1)
    offsets = np.mod(np.asarray(offsets, dtype=float), 1.0)
    ref = int(np.argmin(offsets))
    t_ref = lift_offs[ref]
    errors = {}
    for i, t in enumerate(lift_offs):
        if len(t_ref) < 2 or not len(t):
            errors[i] = None
            continue
        k = np.searchsorted(t_ref, t, side="right") - 1
        inside = (k >= 0) & (k < len(t_ref) - 1)
        if not inside.any():
            errors[i] = None
            continue
        k, t = k[inside], t[inside]
        rel = (t - t_ref[k]) / (t_ref[k + 1] - t_ref[k])
        want = (offsets[i] - offsets[ref]) % 1.0
        err = np.abs(np.mod(rel - want + 0.5, 1.0) - 0.5)
        errors[i] = float(np.median(err))
    known = [e for e in errors.values() if e is not None]
    return {"legs": errors, "worst": max(known) if len(known) == len(errors) else None}


def robot_quality(x_m: np.ndarray, yaw_rad: np.ndarray, power_w: np.ndarray, mass_kg: float, dt_s: float,
                  legs: dict[str, dict]) -> dict:
    """Cost of transport, heading drift, stall time and slip fraction of a walk."""
    x = np.asarray(x_m, dtype=float)
    distance = float(x[-1] - x[0]) if len(x) else 0.0
    energy = float(np.sum(np.abs(power_w)) * dt_s)
    yaw = np.unwrap(np.asarray(yaw_rad, dtype=float))
    n = max(1, int(round(STALL_WINDOW_S / dt_s)))
    speed = (x[n:] - x[:-n]) / (n * dt_s) if len(x) > n else np.zeros(0)
    slip = max((leg["slip_m"] for leg in legs.values()), default=0.0)
    return {"cost_of_transport": energy / (mass_kg * 9.81 * distance) if distance > 0.01 else None,
            "mechanical_energy_j": energy,
            "heading_drift_deg": float(math.degrees(yaw[-1] - yaw[0])) if len(yaw) else 0.0,
            # the stalled share of the windows, over the whole span (a window's n samples are not lost at the end)
            "stall_time_s": float(np.mean(speed < STALL_SPEED_M_S) * len(x) * dt_s) if len(speed) else 0.0,
            "slip_fraction": slip / distance if distance > 0.01 else None}


def _averaged_path(x: np.ndarray, n: int) -> np.ndarray:
    """``x`` averaged over ``n`` samples where the whole window fits (sway removed, no lag), between its
    own first and last samples (so that the path is not shortened at its ends)."""
    if n <= 1 or len(x) <= n:
        return x
    return np.concatenate([x[:1], np.convolve(x, np.ones(n) / n, mode="valid"), x[-1:]])


def path_quality(x_m: np.ndarray, y_m: np.ndarray, yaw_rad: np.ndarray, dt_s: float,
                 breaks: tuple[int, ...] = ()) -> dict:
    """Path length (m), distance along the heading (m, signed), path speed (m/s) and yaw rate (deg/s).

    ``breaks``: sample indices where the path restarts (a reset after a fall); each piece is
    smoothed and measured alone, and the pieces add up.
    """
    x, y, yaw = (np.asarray(a, dtype=float) for a in (x_m, y_m, yaw_rad))
    cuts = [0, *sorted(b for b in set(breaks) if 0 < b < len(x)), len(x)]
    n = max(1, int(round(PATH_SMOOTH_S / dt_s)))
    length = along = turned = 0.0
    for a, b in zip(cuts, cuts[1:]):
        if b - a < 2:
            continue
        xs, ys = _averaged_path(x[a:b], n), _averaged_path(y[a:b], n)
        heading = np.unwrap(yaw[a:b])
        dx, dy = np.diff(xs), np.diff(ys)
        h = _averaged_path(heading, n)
        mid = 0.5 * (h[1:] + h[:-1])
        length += float(np.sum(np.hypot(dx, dy)))
        along += float(np.sum(dx * np.cos(mid) + dy * np.sin(mid)))
        turned += float(heading[-1] - heading[0])
    duration = len(x) * dt_s
    return {"path_length_m": length, "distance_along_heading_m": along,
            "path_speed_m_s": length / duration if duration > 0 else 0.0,
            "yaw_rate_deg_s": math.degrees(turned) / duration if duration > 0 else 0.0}


def gait_quality(traces: dict, leg_names, mass_kg: float, dt_s: float, start: int = 0) -> dict:
    """Per-leg and whole-robot quality of a walk's traces from sample ``start`` on (a transient left out)."""
    force, feet = traces["foot_force_n"][start:], traces["foot_xyz_m"][start:]
    legs = {name: leg_quality(force[:, i], feet[:, i], dt_s) for i, name in enumerate(leg_names)}
    whole = robot_quality(traces["x_m"][start:], traces["yaw_rad"][start:], traces["power_w"][start:], mass_kg,
                          dt_s, legs)
    return {"legs": legs, **whole}
