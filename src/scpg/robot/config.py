"""What a walk and a robot study are asked to do: light records the command line reads its defaults from.

Nothing here imports MuJoCo or a simulator, so that ``scpg robot --help`` starts at once.
"""

from __future__ import annotations

from dataclasses import dataclass

from scpg.backends.registry import backends_with
from scpg.errors import ConfigError, check_choice, check_number

#: The built-in robots (:func:`scpg.robot.specs.robot_names` lists every registered one).
ROBOT_NAMES = ("quadruped", "hexapod", "biped", "ant")

#: ``lock_guard`` values: the guard's recovery action, or ``off`` (:class:`scpg.robot.controller.LockGuard`).
LOCK_GUARDS = ("reset", "clamp", "off")

#: Network presets a walk can run (the full sCPG; docs/model.md): the graded ``paper`` and the earlier ones.
NETWORK_PRESETS = ("paper", "paper-v2", "paper-v1")

#: Conditions ``scpg robot-adapt`` can vary: the :class:`WalkConfig` field and its unit.
CONDITIONS = {"payload": ("payload_kg", "kg"), "slope": ("slope_deg", "deg"), "friction": ("friction", ""),
              "roughness": ("roughness_m", "m")}
#: The values of each condition when none are given.
DEFAULT_VALUES = {"payload": (0.0, 1.0, 2.0, 4.0), "slope": (0.0, -10.0, 10.0), "friction": (1.0, 0.5, 0.25),
                  "roughness": (0.0, 0.02, 0.05)}


@dataclass(frozen=True)
class WalkConfig:
    """One closed-loop walk (units in the names). ``open_loop_voltage_v`` fixes the sensor (open loop).

    A rough floor (``roughness_m`` > 0) is drawn from ``seed``, like the network. ``gait`` (default:
    the robot's), ``speed``, ``turn`` and ``heading_deg`` (held by steering) are the commands at the
    start; ``commands`` changes them during the walk (:func:`scpg.robot.pattern.parse_commands`).
    ``mapping`` (``phase`` or ``drive``; default the robot's) chooses the gait mapping.
    ``sensor_gain`` and ``sensor_offset_v`` condition the FSR reading before the Ref mapping
    (:class:`~scpg.robot.fsr.SensorConditioning`; 1 and 0 V: the paper's direct reading).
    ``preset`` names the network (:data:`NETWORK_PRESETS`).
    """

    model: str = "quadruped"
    duration_s: float = 10.0
    seed: int = 1
    payload_kg: float = 0.0
    friction: float | None = None
    slope_deg: float = 0.0
    roughness_m: float = 0.0
    open_loop_voltage_v: float | None = None
    time_scale: float | None = None
    sensor_rate_hz: float = 100.0
    video: bool = False
    video_fps: float = 25.0
    width: int = 480
    height: int = 360
    realtime: bool = False
    backend: str = "native"
    sensor_feet: tuple[str, ...] | None = None
    lock_guard: str = "reset"
    gait: str | None = None
    speed: float = 1.0
    turn: float = 0.0
    heading_deg: float | None = None
    commands: str = ""
    mapping: str | None = None
    sensor_gain: float = 1.0
    sensor_offset_v: float = 0.0
    preset: str = "paper"

    def conditioning(self):
        """The :class:`~scpg.robot.fsr.SensorConditioning` of ``sensor_gain`` and ``sensor_offset_v``."""
        from scpg.robot.fsr import SensorConditioning

        return SensorConditioning(self.sensor_gain, self.sensor_offset_v)

    def __post_init__(self) -> None:
        from scpg.robot.pattern import Command, parse_commands
        from scpg.robot.specs import robot_spec

        gaits = robot_spec(self.model).gait_names
        self.conditioning()
        if self.mapping is not None:
            check_choice("mapping", self.mapping, ["phase", "drive"])
        if self.gait is not None:
            check_choice(f"gait (of the {self.model})", self.gait, list(gaits))
        Command(self.speed, self.turn)
        if self.heading_deg is not None:
            check_number("heading_deg", self.heading_deg, low=-3600.0, high=3600.0, unit="deg")
        mapping = self.mapping or robot_spec(self.model).gait_parameters.mapping
        for _, fields_ in parse_commands(self.commands):
            if "gait" in fields_:
                check_choice(f"commands gait (of the {self.model})", fields_["gait"], list(gaits))
                if mapping == "drive":
                    raise ConfigError(f"commands gait = {fields_['gait']!r}: a gait switch needs mapping = 'phase' "
                                      "(--mapping phase)")
        check_choice("backend", self.backend, backends_with(streams=True))
        check_choice("lock_guard", self.lock_guard, list(LOCK_GUARDS))
        check_choice("preset", self.preset, list(NETWORK_PRESETS))
        check_number("duration_s", self.duration_s, low=0.05, high=86_400.0)
        check_number("seed", self.seed, low=0, high=2**32 - 1, integer=True)
        check_number("video_fps", self.video_fps, low=1.0, high=120.0)
        check_number("width", self.width, low=16, high=4096, integer=True)
        check_number("height", self.height, low=16, high=4096, integer=True)
