"""A walk composed of parts: the body, the world, the controller (with its sensor chain), the camera, the pacing.

Each part is a frozen, keyword-only record with units in its field names (FlyGym's ``compose``); the
controller's own records (:class:`ControllerConfig`, :class:`SensorChain`) live with the controller, in
:mod:`scpg.robot.control.config`, and are re-exported here;
:func:`scpg.robot.simulation.env.make_robot_env` takes them whole. :class:`~scpg.robot.config.WalkConfig`
is the flat form the command line and the studies speak, and composes these records
(:meth:`~scpg.robot.config.WalkConfig.parts`). Nothing here imports MuJoCo.

The sensor chain is FSR -> conditioning -> rate map: each foot's force (N) becomes an FSR
voltage (:class:`~scpg.sensors.fsr.FSRModel`), the voltages of ``feet`` are averaged into one
reading, :class:`~scpg.sensors.fsr.SensorConditioning` turns it into the voltage Ref is
given, and :class:`~scpg.sensors.mapping.SensorMapping` into Ref's rate (Hz).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scpg.errors import ConfigError, check_number
from scpg.robot.control.config import ControllerConfig, SensorChain
from scpg.sensors.fsr import FSRModel

__all__ = ["Body", "Camera", "ControllerConfig", "FootSensors", "Pacing", "SensorChain", "World"]


@dataclass(frozen=True, kw_only=True)
class Body:
    """The robot: a registered model (:func:`~scpg.robot.specs.robot_names`) and the mass added to its body (kg)."""

    model: str = "quadruped"
    payload_kg: float = 0.0

    def __post_init__(self) -> None:
        from scpg.robot.specs import robot_spec

        robot_spec(self.model)
        check_number("payload_kg", self.payload_kg, low=0.0, high=100.0)


@dataclass(frozen=True, kw_only=True)
class World:
    """The floor: sliding friction (None: the model's), slope along +x (deg, + uphill), a rough floor's RMS
    height (m; 0: flat), drawn from ``seed``."""

    friction: float | None = None
    slope_deg: float = 0.0
    roughness_m: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.friction is not None:
            check_number("friction", self.friction, low=0.01, high=5.0)
        check_number("slope_deg", self.slope_deg, low=-30.0, high=30.0)
        check_number("roughness_m", self.roughness_m, low=0.0, high=0.5)


@dataclass(frozen=True, kw_only=True)
class Camera:
    """A video of the walk: frames per s of robot time, and the frame size in pixels."""

    fps: float = 25.0
    width: int = 480
    height: int = 360

    def __post_init__(self) -> None:
        check_number("video_fps", self.fps, low=1.0, high=120.0)
        check_number("width", self.width, low=16, high=4096, integer=True)
        check_number("height", self.height, low=16, high=4096, integer=True)


@dataclass(frozen=True, kw_only=True)
class Pacing:
    """``realtime``: pace the loop against the wall clock (:class:`~scpg.robot.control.pacing.Pacer`)."""

    realtime: bool = False


class FootSensors:
    """The FSRs under the feet: foot forces (N, one per leg) -> the one reading (V), the mean of ``feet``'s voltages."""

    def __init__(self, fsr: FSRModel, leg_names: tuple[str, ...], feet: tuple[str, ...] | None = None):
        feet = tuple(feet) if feet else tuple(leg_names)
        for f in feet:
            if f not in leg_names:
                raise ConfigError(f"sensor_feet entry {f!r} is not a leg; allowed: {', '.join(leg_names)}")
        self.fsr, self.feet = fsr, feet
        self._index = np.array([leg_names.index(f) for f in feet])
        self.voltages_v = np.zeros(len(leg_names))   # every foot's FSR voltage at the last reading, V

    def reading_v(self, foot_forces_n: np.ndarray) -> float:
        """The FSR reading (V) for foot forces (N): the mean FSR voltage of ``feet``; every foot's voltage
        (the legs' order) stays in :attr:`voltages_v`."""
        self.voltages_v = all_v = self.fsr.voltage_v(np.asarray(foot_forces_n))
        v = all_v[self._index]
        return float(np.add.reduce(v) / v.size)      # np.mean's arithmetic, without its per-call overhead
