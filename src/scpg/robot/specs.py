"""How the sCPG drives each robot: its model file, legs, joints, gait, gains and clocks (no MuJoCo needed).

A robot is an MJCF file plus one :class:`RobotSpec`, registered by name through the
``scpg.robots`` entry-point group (the built-in ones below are :data:`BUILTIN`); an outside
package adds one the same way, with no other edit::

    [project.entry-points."scpg.robots"]
    my-robot = "my_package.robot:SPEC"

with ``SPEC = RobotSpec("my-robot", "trot", legs, GaitParameters(), kp=..., ..., model_file="/path/robot.xml")``.
``scpg live`` reads these on a robot's own computer to emit the same joint targets as the
simulation; :mod:`scpg.robot.simulation.models` builds the MuJoCo environments from them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from scpg.errors import ConfigError, check_number
from scpg.plugins import EntryPoints
from scpg.robot.control.gait import GaitParameters, Leg, LegIK, SprawledLegIK


@dataclass(frozen=True)
class ActuatorLimits:
    """A joint actuator's published limits: a torque-speed line from ``stall_torque_nm`` (N m, at rest)
    to 0 at ``no_load_speed_rad_s`` (rad/s) while it drives the joint; braking, it holds up to the stall
    torque. ``source``: the robot or servo they are taken from, and where they are published.
    ``continuous_torque_nm``: the torque it can hold over a walk (N m; None where nobody publishes one),
    ``continuous_source`` where that number comes from, or that it is an estimate."""

    stall_torque_nm: float
    no_load_speed_rad_s: float
    source: str
    continuous_torque_nm: float | None = None
    continuous_source: str = ""

    def __post_init__(self) -> None:
        check_number("actuators.stall_torque_nm", self.stall_torque_nm, low=1e-3, high=1e4, unit="N m")
        check_number("actuators.no_load_speed_rad_s", self.no_load_speed_rad_s, low=1e-2, high=1e4, unit="rad/s")
        if self.continuous_torque_nm is not None:
            check_number("actuators.continuous_torque_nm", self.continuous_torque_nm, low=1e-4,
                         high=self.stall_torque_nm, unit="N m")

    def torque_range_nm(self, speed_rad_s):
        """``(low, high)`` torque (N m) the actuator can give at joint speed ``speed_rad_s`` (rad/s, arrays)."""
        import numpy as np

        tau, w0 = self.stall_torque_nm, self.no_load_speed_rad_s
        w = np.asarray(speed_rad_s, dtype=float)
        # the line where the joint moves the torque's way, the stall torque where it does not (w / w0 -> 0: 1 - 0
        # is exactly 1): the same numbers as a branch per sign
        high = tau * np.maximum(0.0, 1.0 - np.maximum(w, 0.0) / w0)
        low = -tau * np.maximum(0.0, 1.0 + np.minimum(w, 0.0) / w0)
        return low, high


#: Solo-8's actuator module (Grimminger et al., "An Open Torque-Controlled Modular Robot Architecture for
#: Legged Locomotion Research", IEEE RA-L 2020): 2.7 N m peak at the joint (12 A through its 9:1 belt
#: drive). Its no-load speed is not published there: 24 V x 300 rpm/V (its T-Motor MN4004 KV300) / 9 =
#: 800 rpm = 84 rad/s, an estimate, and never reached here (the gaits stay under 30 rad/s).
SOLO_MODULE = ActuatorLimits(2.7, 84.0, "Solo-8 / ODRI actuator module: 2.7 N m peak (Grimminger et al. 2020); "
                                        "84 rad/s no-load, estimated from its motor's KV and 24 V",
                             continuous_source="not published (the paper gives the 12 A peak only): none assumed")
#: The Dynamixel AX-12A of the PhantomX class of hexapods (ROBOTIS e-Manual, AX-12A): stall torque
#: 1.5 N m at 12 V, no-load speed 59 rpm = 6.18 rad/s at 12 V.
AX_12A = ActuatorLimits(1.5, 59.0 * 2.0 * math.pi / 60.0,
                        "Dynamixel AX-12A (ROBOTIS e-Manual): 1.5 N m stall, 59 rpm no-load, at 12 V",
                        continuous_torque_nm=0.3,
                        continuous_source="ROBOTIS e-Manual, AX-12A: stable motion with loads of 1/5 or less of the "
                                          "stall torque (0.3 N m)")


@dataclass(frozen=True)
class PositionServo:
    """A position servo's own control law, run at every physics step on the goal position the bus last sent
    (Dynamixel protocol 1.0, the AX series: ROBOTIS e-Manual, AX-12A, "Compliance Margin", "Compliance Slope",
    "Punch"). Within ``margin_ticks`` of the goal the motor is off; beyond, its drive starts at ``punch`` (a
    fraction of full drive) and rises to full over ``slope_ticks`` more of position error. The motor gives
    ``stall (drive - w / w0)`` at joint speed ``w``, a DC motor whose full drive is the
    :class:`ActuatorLimits` torque-speed line, held within the stall torque either way. ``tick_rad``: one tick
    of goal position (rad), the grid the goal is sent on. The e-Manual's figure of torque against error is lost
    from its text; the ramp from punch to full over the slope is our reading of it (docs/robots.md)."""

    tick_rad: float
    margin_ticks: float
    slope_ticks: float
    punch: float
    source: str

    def __post_init__(self) -> None:
        check_number("servo.tick_rad", self.tick_rad, low=1e-6, high=0.1, unit="rad")
        check_number("servo.margin_ticks", self.margin_ticks, low=0.0, high=255.0)
        check_number("servo.slope_ticks", self.slope_ticks, low=1.0, high=254.0)
        check_number("servo.punch", self.punch, low=0.0, high=1.0)

    @property
    def stiffness_nm_per_rad(self) -> float:
        """The slope of its torque against position error in the ramp, per N m of stall torque (1/rad)."""
        return (1.0 - self.punch) / (self.slope_ticks * self.tick_rad)


#: The AX-12A's servo at its factory settings (ROBOTIS e-Manual, AX-12A control table: CW/CCW Compliance Margin
#: 1, CW/CCW Compliance Slope 32, Punch 32 of 1023; goal position 0-1023 over 300 deg, 0.29 deg a tick).
AX_12A_SERVO = PositionServo(math.radians(300.0) / 1023, 1.0, 32.0, 32.0 / 1023.0,
                             "Dynamixel AX-12A factory settings (ROBOTIS e-Manual): compliance margin 1, "
                             "slope 32, punch 32/1023; 300 deg over 1023 ticks")


@dataclass(frozen=True)
class RobotSpec:
    """How the sCPG drives one robot.

    Parameters
    ----------
    name : ``quadruped``, ``hexapod`` or ``biped``.
    gait : key of :data:`~scpg.robot.control.gait.GAITS`.
    legs : hip/lift joints, foot geom and joint conventions of every leg.
    gait_parameters : motor filter and amplitudes (rad).
    kp : PD stiffness, N m / rad; kd : PD damping, N m s / rad.
    time_scale : robot seconds per network second (1 = the network runs in the robot's time).
    timestep_s : physics step, s; frame_skip : physics steps per control step.
    min_height_m : the body is fallen below this height (m) ...
    min_upright : ... or when the z component of its up axis falls below this.
    notes : where the model comes from (copied into every walk's summary).
    model_file : the MJCF file: a name in scpg's ``robot/simulation/assets`` folder, or a path; with ``gym_id``, a
        name in Gymnasium's MuJoCo assets (the rough floor is built from it).
    gym_id : build the robot as this registered Gymnasium environment (e.g. ``Ant-v5``) instead of
        scpg's walker around ``model_file``; ``gym_options`` are passed to ``gymnasium.make``.
    planar : the model's root is x/z slides (a boom), not a free joint: the observation drops x only.
    gaits : the gaits it walks, its default first (default: ``gait``, then every gait of
        :data:`~scpg.robot.control.pattern.GAIT_PATTERNS` that names exactly its legs).
    feedforward : ``(velocity, inertia)`` fractions (0..1): the targets' velocity times ``kd`` and their
        acceleration times the joint's inertia (the mass matrix's diagonal, armature included) are added
        to the PD torque in these proportions, so the joints track the gait instead of lagging it.
    load_acceptance : ``(gain, fraction)``: the lift joint's PD gains (kp, and kd as its square root)
        start each stance at ``gain`` times their value and reach it after ``fraction`` of the stance,
        so a landing foot takes the load over from the leaving one instead of snatching it;
        ``None``: constant gains.
    actuators : the joints' torque-speed limits (:class:`ActuatorLimits`, from the real robot of its class);
        ``None``: ideal torque sources within the model's ``ctrlrange``.
    servo : the joints are position servos with this law (:class:`PositionServo`, run at every physics step on the
        goal positions ``scpg live --dynamixel`` sends, one a control period; ``kp``, ``kd``, ``feedforward`` and
        ``load_acceptance`` are then unused); ``None``: torque sources, the PD torque of each control step held
        within ``actuators``' line at every physics step.
    max_speed : the largest ``--speed`` it is offered (stride scale, up to
        :data:`~scpg.robot.control.pattern.DRIVE_MAX`): the fastest at which it keeps its gait targets.
    abduction_gains : ``(kp, kd)`` of the abduction joints (N m / rad, N m s / rad); ``None``: ``kp`` and ``kd``.
        They hold the body up sideways, so they are stiffer than the sagittal joints.
    """

    name: str
    gait: str
    legs: tuple[Leg, ...]
    gait_parameters: GaitParameters
    kp: float
    kd: float
    time_scale: float
    timestep_s: float
    frame_skip: int
    min_height_m: float
    min_upright: float = 0.3
    body: str = "torso"
    notes: str = ""
    feedforward: tuple[float, float] = (0.0, 0.0)
    load_acceptance: tuple[float, float] | None = None
    model_file: str | None = None
    gym_id: str | None = None
    gym_options: tuple[tuple[str, object], ...] = ()
    planar: bool = False
    gaits: tuple[str, ...] | None = None
    actuators: ActuatorLimits | None = None
    abduction_gains: tuple[float, float] | None = None
    max_speed: float = 1.5
    servo: PositionServo | None = None

    def __post_init__(self) -> None:
        if self.servo is not None and self.actuators is None:
            raise ConfigError(f"robot {self.name!r} has a servo law but no actuators; allowed: a servo with its "
                              "ActuatorLimits (its stall torque and no-load speed)")
        if self.model_file is None and self.gym_id is None:
            raise ConfigError(f"robot {self.name!r} has neither model_file nor gym_id; allowed: an MJCF file, "
                              "or a Gymnasium environment id")
        for what, value in zip(("velocity", "inertia"), self.feedforward):
            check_number(f"{self.name}.feedforward {what}", value, low=0.0, high=1.0)
        check_number(f"{self.name}.max_speed", self.max_speed, low=0.0, high=1.5)
        if self.load_acceptance is not None:
            gain, fraction = self.load_acceptance
            check_number(f"{self.name}.load_acceptance gain", gain, low=0.0, high=1.0)
            check_number(f"{self.name}.load_acceptance fraction", fraction, low=1e-3, high=1.0)

    @property
    def control_dt_s(self) -> float:
        return self.timestep_s * self.frame_skip

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The driven joints, in the targets' order: each leg's hip and lift, then the abduction joints, then the
        knee joints (the tibias of sprawled three-joint legs)."""
        return (tuple(j for leg in self.legs for j in (leg.hip_joint, leg.lift_joint))
                + tuple(leg.abduction_joint for leg in self.legs if leg.abduction_joint is not None)
                + tuple(leg.knee_joint for leg in self.legs if leg.knee_joint is not None))

    @property
    def gait_names(self) -> tuple[str, ...]:
        """The gaits it walks, its default first."""
        if self.gaits is not None:
            return self.gaits
        from scpg.robot.control.pattern import GAIT_PATTERNS

        legs = {leg.name for leg in self.legs}
        fits = [n for n, p in GAIT_PATTERNS.items() if set(p.offsets) == legs]
        return (self.gait, *(n for n in fits if n != self.gait))

    def model_path(self) -> str:
        """The MJCF file this robot is built from."""
        if self.gym_id is not None:
            from gymnasium.envs.mujoco.mujoco_env import expand_model_path

            return expand_model_path(self.model_file)
        path = Path(self.model_file)
        if not path.is_absolute():
            from importlib import resources

            path = Path(str(resources.files("scpg.robot.simulation") / "assets" / self.model_file))
        return str(path)


# Ant-v5: forward is +x. hip_i rotate about z; ankle_i bend the lower leg down for |angle| up.
# Leg 1 (+x+y) = LF, 4 (+x-y) = RF, 2 (-x+y) = LH, 3 (-x-y) = RH (checked in docs/model.md).
_ANT_LEGS = (
    Leg("LF", "hip_1", "ankle_1", "left_ankle_geom", 0.0, 1.0, -1.0, -1.0),
    Leg("RF", "hip_4", "ankle_4", "fourth_ankle_geom", 0.0, 1.0, 1.0, -1.0),
    Leg("LH", "hip_2", "ankle_2", "right_ankle_geom", 0.0, -1.0, -1.0, 1.0),
    Leg("RH", "hip_3", "ankle_3", "third_ankle_geom", 0.0, -1.0, 1.0, 1.0),
)
_QUAD_LEGS = tuple(Leg(n, f"hip_{n}", f"knee_{n}", f"foot_{n}", abduction_joint=f"abd_{n}")
                   for n in ("LF", "RF", "LH", "RH"))
_HEX_LEGS = tuple(Leg(n, f"hip_{n}", f"lift_{n}", f"foot_{n}", 0.0, 0.0, -1.0 if n[0] == "L" else 1.0, 1.0)
                  for n in ("L1", "L2", "L3", "R1", "R2", "R3"))
_BIPED_LEGS = tuple(Leg(n, f"hip_{n}", f"knee_{n}", f"foot_{n}", 0.0, 0.15, 1.0, 1.0) for n in ("L", "R"))

# The gains, clocks and trajectories below meet the gait targets of docs/robots.md on seeds the
# tuning never saw ("Gait quality, measured"); `python -m scpg.robot.studies.targets` remeasures them.
# Each robot offers only the gaits it walks as offered (clearance, contact order, drift; docs/robots.md,
# "Gaits offered"): the quadruped's pace falls on 3 of 5 seeds and its bound lifts its hind pair 0.05-0.07
# cycle late, the biped falls above speed 1.25 (2 of 5 seeds at 1.5), the hexapod's tetrapod
# drifts 16 deg per 10 s and its wave's 1/6-cycle swing is too fast for the AX-12A (0.8 cm of clearance).
QUADRUPED = RobotSpec("quadruped", "trot", _QUAD_LEGS,
                           GaitParameters(leg_ik=LegIK(0.16, 0.16, 0.27, 0.045, 0.06, turn_stride_m=0.03)),
                           kp=15.0, kd=0.5, time_scale=1.65, timestep_s=0.002, frame_skip=5, min_height_m=0.12,
                           feedforward=(0.3, 0.15), load_acceptance=(0.5, 0.4),
                           notes="scpg/assets/quadruped.xml", model_file="quadruped.xml", actuators=SOLO_MODULE,
                           abduction_gains=(80.0, 1.2), gaits=("trot", "walk"))
HEXAPOD = RobotSpec("hexapod", "tripod", _HEX_LEGS,
                         GaitParameters(hip_amplitude_rad=0.35, lift_amplitude_rad=0.56),
                         kp=4.0, kd=0.08, time_scale=3.25, timestep_s=0.002, frame_skip=5, min_height_m=0.05,
                         feedforward=(0.45, 0.75), load_acceptance=(0.2, 0.4),
                         notes="scpg/assets/hexapod.xml", model_file="hexapod.xml", actuators=AX_12A,
                         gaits=("tripod",))
BIPED = RobotSpec("biped", "biped", _BIPED_LEGS,
                       GaitParameters(leg_ik=LegIK(0.24, 0.24, 0.42, 0.12, 0.06)),
                       kp=60.0, kd=2.0, time_scale=3.6, timestep_s=0.002, frame_skip=5, min_height_m=0.3,
                       feedforward=(0.3, 0.15), load_acceptance=(0.3, 0.3),
                       notes="scpg/assets/planar_biped.xml, torso on a planarising boom",
                       model_file="planar_biped.xml", planar=True, actuators=SOLO_MODULE, max_speed=1.25)
#: The PhantomX class's legs (Interbotix/Mark_III_CM9, Hex_Cfg.h: the Phoenix code Trossen Robotics' Interbotix ships
#: for the PhantomX AX Hexapod Mark III): coxa axes at (+-120, +-60) mm (front and hind legs, mounted at 45 deg) and
#: (0, +-100) mm (middle legs); coxa 52 mm, femur 66 mm, tibia 133 mm; the neutral foot 147 mm out from the coxa axis
#: and 60 mm below the femur axes (its start position, 25 mm, plus the 35 mm its PS4 input raises the body to stand).
_PHANTOMX_MOUNTS = tuple((n, x, y, math.radians(deg)) for n, x, y, deg in (
    ("L1", 0.120, 0.060, 45.0), ("L2", 0.0, 0.100, 90.0), ("L3", -0.120, 0.060, 135.0),
    ("R1", 0.120, -0.060, -45.0), ("R2", 0.0, -0.100, -90.0), ("R3", -0.120, -0.060, -135.0)))
_PHANTOMX_LEGS = tuple(Leg(n, f"coxa_{n}", f"femur_{n}", f"foot_{n}", hip_direction=-1.0 if n[0] == "L" else 1.0,
                           knee_joint=f"tibia_{n}") for n, *_ in _PHANTOMX_MOUNTS)
#: A PhantomX-class hexapod: 18 AX-12A servos, three per leg (docs/robots.md, "PhantomX-class hexapod"). Its clock,
#: 8 (a step cycle of 1.4 s), is set by the wave gait: a sixth of a cycle is all its swing has, and the AX-12A's
#: 6.2 rad/s must lift the foot 2 cm in it. Its servo runs every 4 ms (frame_skip 2), without feedforward: at the
#: project's 10 ms the stiff servo chattered on lightly loaded feet (turning slip 35 %, against 4 % here), and the
#: phase, which moves once per 8 ms of robot time at this clock, is a staircase whose derivatives the feedforward
#: would follow.
PHANTOMX = RobotSpec("phantomx", "tripod", _PHANTOMX_LEGS,
                     GaitParameters(lift_profile="sine", tau_phase_ms=300.0,
                                    sprawled_ik=SprawledLegIK(0.052, 0.066, 0.133, 0.147, 0.060, 0.03, 0.036,
                                                              _PHANTOMX_MOUNTS, turn_stride_rad=0.45, swing_out=1.1)),
                     kp=30.0, kd=0.4, time_scale=8.0, timestep_s=0.002, frame_skip=2, min_height_m=0.035,
                     notes="scpg/assets/phantomx.xml: a PhantomX-class hexapod (Trossen Robotics / Interbotix PhantomX "
                           "AX Hexapod Mark II-III), 18 AX-12A servos (coxa yaw, femur and tibia pitch per leg). "
                           "Coxa 52, femur 66, tibia 133 mm; coxa axes at (+-120, +-60) mm (45 deg) and (0, +-100) mm; "
                           "neutral foot 147 mm out and 60 mm below the femur axes (Interbotix/Mark_III_CM9, "
                           "Hex_Cfg.h). Body 0.976 kg and 24.4 g per leg link (HumaRobotics/phantomx_description, "
                           "urdf/phantomx.urdf); femur and tibia servos 54.6 g each (ROBOTIS e-Manual, AX-12A); "
                           "2.216 kg in all. AX-12A: 1.5 N m stall, 59 rpm at 12 V (ROBOTIS e-Manual)",
                     model_file="phantomx.xml", actuators=AX_12A, servo=AX_12A_SERVO, gaits=("tripod", "tetrapod", "wave"), max_speed=1.0)
ANT = RobotSpec("ant", "trot", _ANT_LEGS, GaitParameters(hip_amplitude_rad=0.4, lift_amplitude_rad=0.4, mapping="drive"),
                kp=200.0, kd=20.0, time_scale=2.0, timestep_s=0.005, frame_skip=2, min_height_m=0.26,
                notes="Gymnasium MuJoCo Ant-v5 (timestep set to 5 ms, RK4)", model_file="ant.xml", gym_id="Ant-v5",
                gym_options=(("terminate_when_unhealthy", False), ("reset_noise_scale", 0.01)),
                )

ENTRY_POINT_GROUP = "scpg.robots"
#: The built-in robots: name -> the spec's ``module:attribute`` (the ``scpg.robots`` entry points of
#: pyproject.toml, repeated for a source tree that was never installed; tested).
BUILTIN = {"quadruped": "scpg.robot.specs:QUADRUPED", "hexapod": "scpg.robot.specs:HEXAPOD",
           "biped": "scpg.robot.specs:BIPED", "ant": "scpg.robot.specs:ANT", "phantomx": "scpg.robot.specs:PHANTOMX"}
#: The robots by name (:class:`~scpg.plugins.EntryPoints` of ``scpg.robots``; run-time ones by
#: :func:`register_robot`).
REGISTRY = EntryPoints(ENTRY_POINT_GROUP, BUILTIN, RobotSpec, "robot")


def working_robots() -> tuple[str, ...]:
    """The registered robots whose specs load (a broken plug-in is left out, with a warning)."""
    return tuple(REGISTRY.working())


def robot_names() -> tuple[str, ...]:
    """Every registered robot, the built-in ones first (nothing is loaded)."""
    return tuple(REGISTRY.names())


def robot_spec(name: str) -> RobotSpec:
    """The robot registered as ``name``; an unknown name lists the registered ones."""
    spec = REGISTRY.get(name)
    if spec is None:
        raise ConfigError(f"model = {name!r} is not allowed; allowed: {REGISTRY.allowed()}")
    return spec


def register_robot(spec: RobotSpec) -> RobotSpec:
    """Make ``spec`` available by its name in this process (an entry point does it for an installed package)."""
    REGISTRY.add(spec.name, spec)
    return spec


def unregister_robot(name: str) -> None:
    REGISTRY.remove(name)


def clear_cache() -> None:
    """Forget the entry points read so far (tests; after installing a plug-in in a running process)."""
    REGISTRY.clear_cache()


class _Robots(Mapping):
    """Every registered robot by name (read-only; :func:`register_robot` adds one)."""

    def __getitem__(self, name: str) -> RobotSpec:
        try:
            return robot_spec(name)
        except ConfigError:
            raise KeyError(name) from None

    def __iter__(self) -> Iterator[str]:
        return iter(robot_names())

    def __len__(self) -> int:
        return len(robot_names())


#: The registered robots, by name.
ROBOTS: Mapping[str, RobotSpec] = _Robots()


