"""The compiled PD servo of :meth:`scpg.robot.simulation.env.SCPGWrapper.pd_control` (imported on first use;
:func:`scpg.jit.compiled` gives its ahead-of-time build where there is one).

Arithmetic only (no transcendental functions, no fused multiply-adds): the numbers of the numpy form,
operation for operation, that :func:`scpg.robot.simulation.env.pd_commands_numpy` keeps (tested equal).
"""

from __future__ import annotations

import math

from scpg.jit import numba


@numba.njit(cache=True, nogil=True)
def pd_commands(targets, qpos, qvel, mass_matrix, qadr, vadr, m_diag, kp, kd, leg_phase, duty, accept_gain,
                accept_fraction, last_targets, last_velocity, first, dt, f_velocity, f_inertia, stall_nm,
                no_load_rad_s, act, gear, ctrl_lo, ctrl_hi, ctrl):
    """Motor commands into ``ctrl`` (actuator units, every actuator; ``act[j]`` drives joint ``j``) that pull
    the joints to ``targets`` (rad), from MuJoCo's ``qpos`` (rad), ``qvel`` (rad/s) and ``mass_matrix``
    (``data.M``) at the joints' ``qadr``, ``vadr`` and diagonal entries ``m_diag``.

    torque = kp (q* - q) + kd (f_v dq*/dt - dq/dt) + f_i M_jj d2q*/dt2, the derivatives over ``dt`` (s) from
    ``last_targets`` and ``last_velocity``, which are then updated in place (``first`` = 1: they start as the
    targets held still); with ``accept_fraction > 0`` the lift joints (odd joints of the legs' pairs, one per
    ``leg_phase``) have kp times g and kd times sqrt(g), g ramping from ``accept_gain`` to 1 over the first
    ``accept_fraction`` of stance (``duty``: the duty factor); with ``stall_nm > 0`` the torque stays within
    the torque-speed line from ``stall_nm`` (N m) at rest to 0 at ``no_load_rad_s`` (rad/s); then
    torque / gear, clipped to ``[ctrl_lo, ctrl_hi]``.
    """
    n = targets.shape[0]
    n_legs = leg_phase.shape[0]
    feedforward = f_velocity != 0.0 or f_inertia != 0.0
    ctrl[:] = 0.0
    for j in range(n):
        kp_j, kd_j = kp[j], kd[j]
        if accept_fraction > 0.0 and j % 2 == 1 and j < 2 * n_legs:
            into_stance = (leg_phase[j // 2] - (1.0 - duty)) / (duty * accept_fraction)
            g = accept_gain + (1.0 - accept_gain) * min(into_stance, 1.0) if into_stance >= 0.0 else 1.0
            kp_j, kd_j = kp_j * g, kd_j * math.sqrt(g)
        w = qvel[vadr[j]]
        torque = kp_j * (targets[j] - qpos[qadr[j]])
        if feedforward:
            if first:
                last_targets[j], last_velocity[j] = targets[j], 0.0
            v = (targets[j] - last_targets[j]) / dt
            accel = (v - last_velocity[j]) / dt
            last_targets[j], last_velocity[j] = targets[j], v
            torque += kd_j * (f_velocity * v - w) + f_inertia * mass_matrix[m_diag[j]] * accel
        else:
            torque -= kd_j * w
        if stall_nm > 0.0:
            high = stall_nm * max(0.0, 1.0 - max(w, 0.0) / no_load_rad_s)
            low = -stall_nm * max(0.0, 1.0 + min(w, 0.0) / no_load_rad_s)
            torque = min(max(torque, low), high)
        ctrl[act[j]] = min(max(torque / gear[j], ctrl_lo[j]), ctrl_hi[j])


@numba.njit(cache=True, nogil=True)
def line_commands(torque, qvel, vadr, stall_nm, no_load_rad_s, act, gear, ctrl_lo, ctrl_hi, ctrl):
    """A torque source's commands for one physics step: each joint's ``torque`` (N m, the PD torque of the control
    step) held within the torque-speed line at this step's joint speed ``qvel[vadr[j]]`` (rad/s; ``stall_nm`` 0:
    no line), then over ``gear`` and clipped to ``[ctrl_lo, ctrl_hi]`` into ``ctrl[act[j]]``."""
    for j in range(torque.shape[0]):
        t = torque[j]
        if stall_nm > 0.0:
            w = qvel[vadr[j]]
            high = stall_nm * max(0.0, 1.0 - max(w, 0.0) / no_load_rad_s)
            low = -stall_nm * max(0.0, 1.0 + min(w, 0.0) / no_load_rad_s)
            t = min(max(t, low), high)
        ctrl[act[j]] = min(max(t / gear[j], ctrl_lo[j]), ctrl_hi[j])


@numba.njit(cache=True, nogil=True)
def servo_commands(goal, qpos, qvel, qadr, vadr, margin_rad, slope_rad, punch, stall_nm, no_load_rad_s, act, gear,
                   ctrl_lo, ctrl_hi, ctrl):
    """A position servo's commands for one physics step (:class:`~scpg.robot.specs.PositionServo`): the drive
    ``u`` is 0 within ``margin_rad`` of the ``goal`` (rad), then ``punch`` rising to 1 over ``slope_rad`` of
    position error; the motor gives ``stall_nm (u - w / no_load_rad_s)`` at joint speed ``w`` (rad/s), a DC
    motor whose full drive is the torque-speed line, held within +-``stall_nm``; then over ``gear`` and clipped
    to ``[ctrl_lo, ctrl_hi]`` into ``ctrl[act[j]]``."""
    for j in range(goal.shape[0]):
        e = goal[j] - qpos[qadr[j]]
        a = abs(e)
        u = 0.0
        if a > margin_rad:
            u = min(1.0, punch + (1.0 - punch) * (a - margin_rad) / slope_rad)
            if e < 0.0:
                u = -u
        t = stall_nm * (u - qvel[vadr[j]] / no_load_rad_s)
        t = min(max(t, -stall_nm), stall_nm)
        ctrl[act[j]] = min(max(t / gear[j], ctrl_lo[j]), ctrl_hi[j])
