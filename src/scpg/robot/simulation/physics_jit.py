"""A control step's physics in one compiled call: MuJoCo's own ``mj_step``, called from numba, with the servo law
between the steps (imported on first use; :func:`scpg.jit.compiled` gives its ahead-of-time build where there is
one, else numba's JIT, cached on disk).

:meth:`scpg.robot.simulation.env.SCPGWrapper._physics` in Python costs a call into the servo's kernel, a copy into
``data.ctrl`` and a call into MuJoCo per physics step; here the loop runs in compiled code and calls the C library
the ``mujoco`` package loaded (the same ``libmujoco``, found by its symbols once the library is loaded for numba's
linker), so the physics is MuJoCo's, step for step. Its ahead-of-time build is a module of its own
(``scpg._aot_robot``), loaded once MuJoCo's library is, so that a network run never loads MuJoCo.
"""

from __future__ import annotations

import llvmlite.binding
from numba import njit, types

from scpg.jit import library_path
from scpg.robot.control.servo_jit import line_commands, servo_commands

#: The servo law between physics steps: none (the control step's commands held), a torque source's line, a
#: position servo.
HELD, LINE, POSITION = 0, 1, 2

llvmlite.binding.load_library_permanently(library_path("mujoco", "libmujoco.so*"))   # its symbols, for numba
_mj_step = types.ExternalFunction("mj_step", types.void(types.voidptr, types.voidptr))
_mj_rne_post_constraint = types.ExternalFunction("mj_rnePostConstraint", types.void(types.voidptr, types.voidptr))


@njit(cache=True, nogil=True)
def physics_steps(model, data, n_frames, law, ctrl, data_ctrl, torque, goal, qpos, qvel, qadr, vadr, margin_rad,
                  slope_rad, punch, stall_nm, no_load_rad_s, act, gear, ctrl_lo, ctrl_hi):
    """``n_frames`` MuJoCo steps of ``model``/``data`` (their ``_address``), each with ``ctrl`` copied into
    ``data_ctrl`` (``data.ctrl``) first; ``ctrl`` is the first step's commands, and before every later step the
    servo ``law`` (:data:`LINE`: the torque source's line on ``torque``; :data:`POSITION`: the position servo towards
    ``goal``) makes the next from this step's joint speeds; then ``mj_rnePostConstraint`` (the contact forces a
    Gymnasium environment reads after a step)."""
    for k in range(n_frames):
        if k and law == LINE:
            line_commands(torque, qvel, vadr, stall_nm, no_load_rad_s, act, gear, ctrl_lo, ctrl_hi, ctrl)
        elif k and law == POSITION:
            servo_commands(goal, qpos, qvel, qadr, vadr, margin_rad, slope_rad, punch, stall_nm, no_load_rad_s, act,
                           gear, ctrl_lo, ctrl_hi, ctrl)
        data_ctrl[:] = ctrl
        _mj_step(model, data)
    _mj_rne_post_constraint(model, data)
