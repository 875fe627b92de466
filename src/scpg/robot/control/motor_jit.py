"""The compiled loop of :meth:`scpg.robot.control.gait.MotorFilter.update` (imported on first use;
:func:`scpg.jit.compiled` gives its ahead-of-time build where there is one).

Arithmetic only, in the order of the Python loop (:meth:`~scpg.robot.control.gait.MotorFilter.update_reference`,
tested equal): the state travels as one float64 array, an unknown burst length as NaN.
"""

from __future__ import annotations

import math

from scpg.jit import numba

#: Positions in the state array.
T_MS, M_A, M_B, U, V, SIDE, PHASE, REF, REF_T, BURST_A, BURST_B, CYCLE_REF, CYCLE_REF_T = range(13)
#: Positions in the constants array.
FLOOR, K_MOTOR, K_HIP, SWITCH, DEN_A, DEN_B, DT, K_PHASE, RUN_ON, CYCLE, ONSET_DELAY = range(11)


@numba.njit(cache=True, nogil=True)
def motor_update(count_a, count_b, state, constants, onsets):
    """Advance ``state`` (float64, the positions above) by one network step per spike count of A and of B
    (float64); each burst onset's time (network ms) goes into ``onsets`` (room for one per step). Returns
    how many onsets came."""
    floor, k_motor, k_hip, switch = constants[FLOOR], constants[K_MOTOR], constants[K_HIP], constants[SWITCH]
    den_a, den_b, dt, k_phase = constants[DEN_A], constants[DEN_B], constants[DT], constants[K_PHASE]
    run_on, cycle, onset_delay = constants[RUN_ON], constants[CYCLE] != 0.0, constants[ONSET_DELAY]
    t, m_a, m_b, v, side = state[T_MS], state[M_A], state[M_B], state[V], int(state[SIDE])
    phase, ref, ref_t = state[PHASE], state[REF], state[REF_T]
    burst_a, burst_b, cycle_ref, cycle_ref_t = state[BURST_A], state[BURST_B], state[CYCLE_REF], state[CYCLE_REF_T]
    u = state[U]
    n_onsets = 0
    for k in range(count_a.shape[0]):
        t = t + dt
        m_a += k_motor * (count_a[k] / den_a - m_a)
        m_b += k_motor * (count_b[k] / den_b - m_b)
        u = (m_a - m_b) / (m_a + m_b + floor)
        v += k_hip * (u - v)
        new = 1 if u > switch and side != 1 else (-1 if u < -switch and side != -1 else 0)
        if new != 0:                          # a burst onset: the other's burst length, a new phase reference
            began = t - onset_delay
            if side == -new:
                length = began - ref_t
                if new == 1:
                    burst_b = length if math.isnan(burst_b) else burst_b + 0.3 * (length - burst_b)
                else:
                    burst_a = length if math.isnan(burst_a) else burst_a + 0.3 * (length - burst_a)
            side = new
            onsets[n_onsets] = t
            n_onsets += 1
            target = 0.0 if new == 1 else math.pi
            ref = phase + (target - phase + math.pi) % (2.0 * math.pi) - math.pi
            ref_t = began
            if new == 1:
                cycle_ref, cycle_ref_t = ref, began
            if math.isnan(burst_a) and math.isnan(burst_b):
                phase = ref
        if side == 0:
            continue
        if cycle and not math.isnan(burst_a) and not math.isnan(burst_b):
            rate = 2.0 * math.pi / (burst_a + burst_b)
            gained = rate * (t - cycle_ref_t)
            ref_rate = rate if gained < run_on + math.pi else 0.0
            lag = cycle_ref + min(gained, run_on + math.pi) - phase
            phase += dt * min(3.0 * rate, max(0.0, ref_rate + k_phase * lag))
            continue
        own, other = (burst_a, burst_b) if side == 1 else (burst_b, burst_a)
        h = own if not math.isnan(own) and own != 0.0 else other      # Python's ``own or other``
        if math.isnan(h):
            continue
        rate = math.pi / h
        gained = rate * (t - ref_t)
        ref_rate = rate if gained < run_on else 0.0
        lag = ref + min(gained, run_on) - phase
        phase += dt * min(3.0 * rate, max(0.0, ref_rate + k_phase * lag))
    state[T_MS], state[M_A], state[M_B], state[U], state[V], state[SIDE] = t, m_a, m_b, u, v, float(side)
    state[PHASE], state[REF], state[REF_T] = phase, ref, ref_t
    state[BURST_A], state[BURST_B], state[CYCLE_REF], state[CYCLE_REF_T] = burst_a, burst_b, cycle_ref, cycle_ref_t
    return n_onsets
