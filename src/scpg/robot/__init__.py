"""Closed-loop locomotion: the sCPG walks MuJoCo robots (``make_robot_env``), and reads a real FSR (``live``).

Rendering is headless: ``MUJOCO_GL`` defaults to ``egl`` (set it before MuJoCo is
imported to choose ``osmesa`` or ``glfw`` instead).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
