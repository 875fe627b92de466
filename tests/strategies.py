"""Hypothesis strategies that build valid records (attrs' ``tests/strategies.py``): walks and their parts."""

from __future__ import annotations

from hypothesis import strategies as st

from scpg.robot.config import FALL_GUARDS, LOCK_GUARDS, NETWORK_PRESETS, WalkConfig
from scpg.robot.control.reflexes import REFLEX_MODES
from scpg.robot.specs import robot_spec

BUILTIN_ROBOTS = ("quadruped", "hexapod", "biped", "ant")


def finite(lo: float, hi: float):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def walk_configs(draw) -> WalkConfig:
    """A valid :class:`WalkConfig`: any built-in robot, one of its gaits, the conditions within their ranges."""
    model = draw(st.sampled_from(BUILTIN_ROBOTS))
    spec = robot_spec(model)
    legs = [leg.name for leg in spec.legs]
    mapping = draw(st.sampled_from([None, "phase", "drive"]))
    effective = mapping or spec.gait_parameters.mapping
    gaits = [g for g in spec.gait_names if effective == "phase" or g in ("trot", "pace", "bound", "tripod", "biped")]
    # a planar robot cannot turn or steer (refused): it is drawn walking straight; a held heading makes its own turn
    heading = None if spec.planar else draw(st.none() | finite(-180.0, 180.0))
    turn = 0.0 if spec.planar or heading is not None else draw(finite(-1.0, 1.0))
    return WalkConfig(
        model=model, duration_s=draw(finite(0.05, 100.0)), seed=draw(st.integers(0, 2**32 - 1)),
        payload_kg=draw(finite(0.0, 100.0)), friction=draw(st.none() | finite(0.01, 5.0)),
        slope_deg=draw(finite(-30.0, 30.0)), roughness_m=draw(finite(0.0, 0.5)),
        open_loop_voltage_v=draw(st.none() | finite(0.0, 5.0)), time_scale=draw(st.none() | finite(0.01, 100.0)),
        sensor_rate_hz=draw(finite(0.1, 100_000.0)), video=draw(st.booleans()), video_fps=draw(finite(1.0, 120.0)),
        width=draw(st.integers(16, 4096)), height=draw(st.integers(16, 4096)), realtime=draw(st.booleans()),
        sensor_feet=draw(st.none() | st.lists(st.sampled_from(legs), min_size=1, max_size=len(legs), unique=True)
                         .map(tuple)),
        lock_guard=draw(st.sampled_from(LOCK_GUARDS)), gait=draw(st.none() | st.sampled_from(gaits)),
        speed=draw(finite(-spec.max_speed, spec.max_speed)),
        turn=turn, heading_deg=heading,
        mapping=mapping, sensor_gain=draw(finite(-10.0, 10.0)), sensor_offset_v=draw(finite(-10.0, 10.0)),
        preset=draw(st.sampled_from(NETWORK_PRESETS)),
        reflexes=draw(st.sampled_from(REFLEX_MODES if effective == "phase" else ("none",))),
        fall_guard=draw(st.sampled_from(FALL_GUARDS)))
