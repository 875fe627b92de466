"""The compiled joint targets of :meth:`scpg.robot.control.gait.LegGeometry.targets` (imported on first use;
:func:`scpg.jit.compiled` gives its ahead-of-time build where there is one).

The numpy method is the reference: this loop does its arithmetic leg by leg, in the order numpy's expressions
evaluate (``a + b * c * x`` is ``a + ((b * c) * x)``), with the C library's ``sin``, ``cos``, ``acos``,
``atan2`` and ``hypot`` that numpy's loops call (tested equal, number for number, on every robot's geometry).
The geometry travels as a per-leg table and a constants array (:meth:`LegGeometry.packed`; the layout:
:mod:`scpg.robot.control.targets_layout`).
"""

from __future__ import annotations

import math

import numpy as np

from scpg.jit import numba
from scpg.robot.control.targets_layout import (
    ABDUCTS,
    CENTRE_X,
    CENTRE_Y,
    END,
    FORWARD_SIGN,
    GROUND_SPEED,
    HIP_DIRECTION,
    HIP_GAIN,
    HIP_ZERO,
    JOINT_SPACE,
    KIND,
    KNEE_DIRECTION,
    KNEE_ZERO,
    L0,
    L1,
    L2,
    L3,
    L4,
    L5,
    L6,
    L7,
    LEG_IK,
    LIFT_DIRECTION,
    LIFT_GAIN,
    LIFT_ZERO,
    NEUTRAL_X,
    NEUTRAL_Y,
    NEUTRAL_Z,
    SMOOTH,
    SPRAWLED,
    YAW,
)


@numba.njit(cache=True, nogil=True)
def _clip1(v):
    return min(max(v, -1.0), 1.0)


@numba.njit(cache=True, nogil=True)
def _sinc(t):
    """numpy's ``sinc``: ``sin(pi t) / (pi t)`` with ``t = 0`` taken as 1e-20."""
    y = math.pi * (1.0e-20 if t == 0.0 else t)
    return math.sin(y) / y


@numba.njit(cache=True, nogil=True)
def leg_targets(legs, constants, phase_rad, offsets, duty, drives, lift_scale, turn, has_correction, shift,
                retract, extra_lift, extension, out, leg_phase):
    """The joint targets (rad) into ``out`` and each leg's phase (cycle fraction) into ``leg_phase``:
    :meth:`~scpg.robot.control.gait.LegGeometry.targets` at network phase ``phase_rad`` (rad), the legs'
    ``offsets`` (cycle fractions), ``duty`` (stance fraction), per-leg ``drives``, ``lift_scale`` and ``turn``
    (-1..1); ``has_correction`` (1: the reflexes' per-leg ``shift``, ``retract``, ``extra_lift`` and
    ``extension`` apply)."""
    n = offsets.shape[0]
    kind = int(constants[KIND])
    smooth = constants[SMOOTH] != 0.0
    ground = constants[GROUND_SPEED] != 0.0
    cycle = phase_rad / (2.0 * math.pi)
    x = np.empty(n)
    z = np.empty(n)
    swing_len = 1.0 - duty
    for i in range(n):
        p = np.mod(cycle - offsets[i], 1.0)
        if has_correction:
            p = np.mod(p + shift[i], 1.0)
        leg_phase[i] = p
        q = np.mod(p, 1.0)                                  # leg_trajectory's own np.mod
        s_swing = min(max(q / swing_len, 0.0), 1.0)
        s_stance = min(max((q - swing_len) / (1.0 - swing_len), 0.0), 1.0)
        in_swing = q < swing_len
        xi = -math.cos(math.pi * s_swing) if in_swing else 1.0 - 2.0 * s_stance
        lift = math.sin(math.pi * s_swing)
        zi = (lift * lift if smooth else lift) if in_swing else 0.0
        if kind == SPRAWLED and ground:                     # ground_speed_stroke
            u = min(max(q / swing_len, 0.0), 1.0)
            m = -2.0 * swing_len / duty
            u2 = u * u
            u3 = u * u * u
            cubic = (-(2.0 * u3 - 3.0 * u2 + 1.0) + (-2.0 * u3 + 3.0 * u2) + m * (u3 - 2.0 * u2 + u)
                     + m * (u3 - u2))
            if q < swing_len:
                xi = cubic
        if has_correction:
            xi = xi - 2.0 * retract[i]
            zi = zi + extra_lift[i]
        x[i] = xi
        z[i] = zi
    if kind == JOINT_SPACE:
        for i in range(n):
            out[2 * i] = legs[i, HIP_ZERO] + legs[i, HIP_GAIN] * drives[i] * x[i]
            out[2 * i + 1] = legs[i, LIFT_ZERO] + legs[i, LIFT_GAIN] * lift_scale * z[i]
    elif kind == LEG_IK:
        a, b, depth_m, stride, clearance, turn_stride = (constants[L0], constants[L1], constants[L2],
                                                         constants[L3], constants[L4], constants[L5])
        k = 2 * n
        for i in range(n):
            depth = depth_m - clearance * lift_scale * z[i]
            if has_correction:
                depth = depth + depth_m * extension[i]
            if legs[i, ABDUCTS] != 0.0:                     # the foot sideways, the sagittal leg as long as it needs
                side = turn_stride * turn * legs[i, END] * x[i]
                out[k] = math.atan2(side, depth)
                k += 1
                depth = np.hypot(side, depth)
            x_m = stride * drives[i] * x[i]
            d = np.hypot(x_m, depth)
            knee = math.acos(_clip1((d * d - a * a - b * b) / (2.0 * a * b)))
            hip = math.atan2(x_m, depth) + math.acos(_clip1((a * a + d * d - b * b) / (2.0 * a * d)))
            out[2 * i] = legs[i, HIP_ZERO] + legs[i, HIP_DIRECTION] * hip
            out[2 * i + 1] = legs[i, LIFT_DIRECTION] * knee
    else:
        coxa_m, femur_m, tibia_m, depth_m, stride, clearance, turn_rad, swing_out = (
            constants[L0], constants[L1], constants[L2], constants[L3], constants[L4], constants[L5], constants[L6],
            constants[L7])
        mean_drive = 0.0
        for i in range(n):                                  # np.mean of a few legs: a plain sum, then / n
            mean_drive += drives[i]
        mean_drive = mean_drive / n
        forward = stride * mean_drive
        yaw_turn = turn_rad * turn
        aa_bb = femur_m * femur_m + tibia_m * tibia_m
        for i in range(n):
            fx, fy, fz = legs[i, NEUTRAL_X], legs[i, NEUTRAL_Y], legs[i, NEUTRAL_Z]
            cx, cy = legs[i, CENTRE_X], legs[i, CENTRE_Y]
            if turn_rad > 0.0:                              # twist_stroke
                phi = x[i] * yaw_turn
                c, s = math.cos(phi), math.sin(phi)
                along = forward * x[i]
                sinc_half = _sinc(phi / (2.0 * math.pi))
                fx, fy = (c * fx - s * fy + along * _sinc(phi / math.pi),
                          s * fx + c * fy + along * 0.5 * phi * (sinc_half * sinc_half))
            else:
                fx = fx + x[i] * stride * drives[i]
            lift = clearance * lift_scale * z[i]
            if swing_out > 0.0:
                ox, oy = fx - cx, fy - cy
                gain = swing_out * clearance * lift_scale * z[i] * z[i] / np.hypot(ox, oy)
                fx, fy = fx + gain * ox, fy + gain * oy
            fz = fz + (lift + depth_m * (-(extension[i] if has_correction else 0.0)))
            dx, dy = fx - cx, fy - cy
            coxa = np.mod(math.atan2(dy, dx) - legs[i, YAW] + math.pi, 2.0 * math.pi) - math.pi
            r = np.hypot(dx, dy) - coxa_m
            d = np.hypot(r, fz)
            femur = math.atan2(fz, r) + math.acos(_clip1((femur_m * femur_m + d * d - tibia_m * tibia_m)
                                                         / (2.0 * femur_m * d)))
            knee = math.acos(_clip1((aa_bb - d * d) / (2.0 * femur_m * tibia_m)))
            out[2 * i] = legs[i, HIP_ZERO] + legs[i, HIP_DIRECTION] * legs[i, FORWARD_SIGN] * coxa
            out[2 * i + 1] = legs[i, LIFT_ZERO] + legs[i, LIFT_DIRECTION] * femur
            out[2 * n + i] = legs[i, KNEE_ZERO] + legs[i, KNEE_DIRECTION] * (math.pi - knee)
