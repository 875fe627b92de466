"""Closed-loop locomotion: the sCPG walks MuJoCo robots (``make_robot_env``), and reads a real FSR (``live``)."""
