"""MuJoCo, imported for headless rendering: the one place that sets ``MUJOCO_GL``.

MuJoCo reads ``MUJOCO_GL`` when it is imported; unless the user chose one, this
module picks ``egl`` (no display needed) and then imports MuJoCo. Modules of this
package that use MuJoCo or Gymnasium's MuJoCo environments import it from here first.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402

__all__ = ["mujoco"]
