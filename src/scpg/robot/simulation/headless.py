"""MuJoCo, imported for headless rendering: the one place that sets ``MUJOCO_GL``.

MuJoCo reads ``MUJOCO_GL`` when it is imported; unless the user chose one, this
module picks ``egl`` (no display needed) and then imports MuJoCo. Modules of this
package that use MuJoCo or Gymnasium's MuJoCo environments import it from here first.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402


def libmujoco_path() -> str:
    """The path of MuJoCo's C library, the one the ``mujoco`` package loaded (it ships beside the package)."""
    import glob

    found = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
    if not found:   # pragma: no cover - a wheel always ships it
        raise ImportError("libmujoco is not beside the mujoco package: the compiled physics needs it")
    return found[0]


__all__ = ["libmujoco_path", "mujoco"]
