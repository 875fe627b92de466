"""A walk composed of parts: the body, the world, the controller (with its sensor chain), the camera, the pacing.

Each part is a frozen, keyword-only record with units in its field names (FlyGym's ``compose``); the
controller's own records (:class:`ControllerConfig`, :class:`SensorChain`) live with the controller, in
:mod:`scpg.robot.control.config`, and are re-exported here;
:func:`scpg.robot.simulation.env.make_robot_env` takes them whole. :class:`~scpg.robot.config.WalkConfig`
is the flat form the command line and the studies speak, and composes these records
(:meth:`~scpg.robot.config.WalkConfig.plan`). Nothing here imports MuJoCo.

The sensor chain is FSR -> conditioning -> rate map: each foot's force (N) becomes an FSR
voltage (:class:`~scpg.sensors.fsr.FSRModel`), the voltages of ``feet`` are averaged into one
reading, :class:`~scpg.sensors.fsr.SensorConditioning` turns it into the voltage Ref is
given, and :class:`~scpg.sensors.mapping.SensorMapping` into Ref's rate (Hz).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from scpg.errors import ConfigError, check_choice, check_number
from scpg.robot.control.config import ControllerConfig, SensorChain
from scpg.sensors.fsr import FSRModel

__all__ = ["COURSES", "INTEGRATORS", "Body", "Camera", "ControllerConfig", "Course", "CourseLayout", "CourseSegment",
           "FootSensors", "Pacing", "Physics", "SensorChain", "Start", "WalkPlan", "World", "course_layout", "with_path"]

#: ``fall_guard`` values: ``stand`` (after :data:`FALL_GUARD_FALLS` falls within :data:`FALL_GUARD_WINDOW_S` of
#: robot time the robot stands, every foot down, for the rest of the walk) or ``off`` (it keeps walking).
FALL_GUARDS = ("off", "stand")
FALL_GUARD_FALLS = 3
FALL_GUARD_WINDOW_S = 10.0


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
class CourseSegment:
    """One stretch of a course along +x, its length in the robot's strides (None: to the end of the course): a
    ``flat`` floor, a ``rough`` one (``roughness_m`` RMS, drawn from the walk's seed), a ``ramp`` (``slope_deg``, +
    uphill: the floor itself tilts, gravity does not) or a ``friction`` patch (sliding friction ``friction``)."""

    name: str
    strides: float | None
    floor: str = "flat"
    roughness_m: float = 0.0
    slope_deg: float = 0.0
    friction: float | None = None

    def __post_init__(self) -> None:
        check_choice(f"course segment {self.name!r} floor", self.floor, list(COURSE_FLOORS))
        if self.strides is not None:
            check_number(f"course segment {self.name!r} strides", self.strides, low=0.5, high=10_000.0)
        check_number(f"course segment {self.name!r} roughness_m", self.roughness_m, low=0.0, high=0.1)
        check_number(f"course segment {self.name!r} slope_deg", self.slope_deg, low=-30.0, high=30.0)
        if self.friction is not None:
            check_number(f"course segment {self.name!r} friction", self.friction, low=0.01, high=5.0)


#: A course segment's floors (:class:`CourseSegment`).
COURSE_FLOORS = ("flat", "rough", "ramp", "friction")


@dataclass(frozen=True, kw_only=True)
class Course:
    """A named course (``--course``): segments along +x in strides of the walking robot, ``length_strides`` in all
    (the last segment runs to the end), a lane ``half_width_m`` to each side of the start line (a body past it, past
    the end or behind the start has left the course, and the walk stops), and a load in time: ``load_body_masses``
    times the robot's own mass added to its body at ``load_on_fraction`` of the walk's duration and taken off at
    ``load_off_fraction``. ``heading_deg``: the heading a robot that can turn holds on it by steering where the walk
    starts forward with neither a turn nor a heading of its own (None: it is not steered), as a pilot keeps a robot
    in its lane (walking backwards, the heading hold turns the robot round: it is not steered then). ``duration_s``: the walk in which every project robot meets every segment."""

    name: str
    description: str
    segments: tuple[CourseSegment, ...]
    length_strides: float = 240.0
    half_width_m: float = 1.0
    load_body_masses: float = 1.0
    load_on_fraction: float = 1.0 / 3.0
    load_off_fraction: float = 2.0 / 3.0
    heading_deg: float | None = 0.0
    duration_s: float = 60.0


def _course_segments(rough: bool) -> tuple[CourseSegment, ...]:
    """The mixed course's stretches (strides), its floors (``rough``) or all of them flat (its control)."""
    def seg(name, strides, floor, **kw):
        return CourseSegment(name=name, strides=strides, floor=floor if rough else "flat",
                             **(kw if rough else {}))
    return (seg("start", 4, "flat"), seg("rough", 10, "rough", roughness_m=0.02),
            seg("ramp_up", 8, "ramp", slope_deg=10.0), seg("plateau", 4, "flat"),
            seg("ramp_down", 8, "ramp", slope_deg=-10.0), seg("low_friction", 8, "friction", friction=0.3),
            seg("end", None, "flat"))


#: The courses by name (docs/robots.md, "Courses"): ``mixed``, a floor that changes along the path under a load
#: that changes in time, and ``flat``, its control: the same stretches and load on a flat floor.
COURSES = {
    "mixed": Course(name="mixed", description="flat, 2 cm RMS rough, +10 deg ramp, plateau, -10 deg ramp, friction "
                    "0.3, flat to the end; 1 x body mass on from 1/3 to 2/3 of the walk", segments=_course_segments(True)),
    "flat": Course(name="flat", description="the mixed course's stretches and load on a flat floor, its control",
                   segments=_course_segments(False)),
}

#: Each robot's stride (m): the distance its body moves in one step cycle on a flat floor with its defaults, measured
#: (mean speed / step frequency of a 60 s walk, seed 1; the Ant's along its path, since it circles). A robot not
#: listed here strides 2 x its ``LegIK`` stride / its gait's duty factor (the stance stroke over the stance's share
#: of the cycle), or has no course.
COURSE_STRIDE_M = {"quadruped": 0.154, "hexapod": 0.126, "biped": 0.398, "ant": 0.085}
#: Flat floor behind the start line (m): the robot's hind legs stand on it.
COURSE_BEHIND_M = 1.0


def course_stride_m(spec) -> tuple[float, str]:
    """The robot's stride (m) for laying out a course, and where it comes from (:data:`COURSE_STRIDE_M`)."""
    if spec.name in COURSE_STRIDE_M:
        return COURSE_STRIDE_M[spec.name], "measured (60 s flat walk, seed 1)"
    ik = spec.gait_parameters.leg_ik
    if ik is not None:
        from scpg.robot.control.pattern import gait_pattern

        duty = spec.gait_parameters.duty_factor or gait_pattern(spec.gait).duty_factor
        return 2.0 * ik.stride_m / duty, "2 x LegIK stride / duty factor"
    raise ConfigError(f"course for model = {spec.name!r}: no stride length is known for it; allowed: "
                      f"{', '.join(COURSE_STRIDE_M)}, or a robot with LegIK legs")


@dataclass(frozen=True)
class CourseLayout:
    """A course laid out for one robot: each segment's ``(name, floor, x0_m, x1_m, z0_m, z1_m)`` with its
    parameters, x from the start line along +x, z the floor's mean height there (m)."""

    course: Course
    robot: str
    stride_m: float
    stride_source: str
    segments: tuple[dict, ...]

    @property
    def end_m(self) -> float:
        return self.segments[-1]["x1_m"]

    @property
    def behind_m(self) -> float:
        return COURSE_BEHIND_M

    def height_m(self, x_m):
        """The floor's mean height (m; roughness left out) at ``x_m`` (m, a number or an array)."""
        xs = [-COURSE_BEHIND_M] + [s["x0_m"] for s in self.segments] + [self.end_m + 1e3]
        zs = [0.0] + [s["z0_m"] for s in self.segments] + [self.segments[-1]["z1_m"]]
        out = np.interp(x_m, xs, zs)
        return float(out) if np.ndim(out) == 0 else out

    def segment_index(self, x_m) -> np.ndarray:
        """The segment each ``x_m`` (m) lies in (0 before the start line, the last one past the end)."""
        edges = np.array([s["x1_m"] for s in self.segments[:-1]])
        return np.searchsorted(edges, np.asarray(x_m, dtype=float), side="right")

    def left_by(self, x_m: float, y_m: float) -> str | None:
        """Where a body at ``(x_m, y_m)`` (m, world) has left the course: ``"end"`` (past it), ``"side"`` (over
        the lane's half width), ``"back"`` (within 0.3 m of the floor's back edge), or None (still on it)."""
        if x_m > self.end_m:
            return "end"
        if abs(y_m) > self.course.half_width_m:
            return "side"
        if x_m < 0.3 - self.behind_m:
            return "back"
        return None

    def to_json(self) -> dict:
        return {"name": self.course.name, "description": self.course.description, "robot": self.robot,
                "stride_m": self.stride_m, "stride_source": self.stride_source, "length_m": self.end_m,
                "half_width_m": self.course.half_width_m, "duration_s": self.course.duration_s,
                "load_body_masses": self.course.load_body_masses, "load_on_fraction": self.course.load_on_fraction,
                "load_off_fraction": self.course.load_off_fraction, "heading_deg": self.course.heading_deg,
                "segments": [dict(s) for s in self.segments]}


def course_layout(name: str, model: str) -> CourseLayout:
    """Course ``name`` (:data:`COURSES`) laid out in strides of robot ``model`` (:func:`course_stride_m`)."""
    from scpg.robot.specs import robot_spec

    course = COURSES[check_choice("course", name, list(COURSES))]
    spec = robot_spec(model)
    stride, source = course_stride_m(spec)
    fixed = sum(s.strides for s in course.segments if s.strides is not None)
    x, z, out = 0.0, 0.0, []
    for s in course.segments:
        n = s.strides if s.strides is not None else course.length_strides - fixed
        length = n * stride
        rise = length * math.tan(math.radians(s.slope_deg)) if s.floor == "ramp" else 0.0
        out.append({"name": s.name, "floor": s.floor, "strides": n, "length_m": length, "x0_m": x, "x1_m": x + length,
                    "z0_m": z, "z1_m": z + rise, "roughness_m": s.roughness_m, "slope_deg": s.slope_deg,
                    "friction": s.friction})
        x, z = x + length, z + rise
    return CourseLayout(course, spec.name, stride, source, tuple(out))


@dataclass(frozen=True, kw_only=True)
class World:
    """The floor: sliding friction (None: the model's), slope along +x (deg, + uphill), a rough floor's RMS
    height (m; 0: flat), drawn from ``seed``; or a named ``course`` (:data:`COURSES`; None: none), whose floor and
    load replace those (its roughness drawn from ``seed`` too)."""

    friction: float | None = None
    slope_deg: float = 0.0
    roughness_m: float = 0.0
    seed: int = 0
    course: str | None = None

    def __post_init__(self) -> None:
        if self.friction is not None:
            check_number("friction", self.friction, low=0.01, high=5.0)
        check_number("slope_deg", self.slope_deg, low=-30.0, high=30.0)
        check_number("roughness_m", self.roughness_m, low=0.0, high=0.5)
        if self.course is not None:
            check_choice("course", self.course, list(COURSES))
            given = [f"{k} = {v:g}" for k, v in (("friction", self.friction), ("slope_deg", self.slope_deg),
                                                 ("roughness_m", self.roughness_m)) if v]
            if given:
                raise ConfigError(f"course = {self.course!r} lays its own floor, so {given[0]} cannot go with it; "
                                  "allowed with a course: friction None, slope_deg 0, roughness_m 0")


#: MuJoCo's integrators, by the names its XML uses (``<option integrator=...>``), lower case.
INTEGRATORS = ("euler", "rk4", "implicit", "implicitfast")


@dataclass(frozen=True, kw_only=True)
class Physics:
    """MuJoCo's step: its length (ms; None: the robot's own, ``RobotSpec.timestep_s``) and its integrator
    (:data:`INTEGRATORS`; None: the model's own). The control period stays the robot's: it must be a whole
    number of physics steps (:meth:`frame_skip`), and the servo law, or a torque source's line, runs at each."""

    step_ms: float | None = None
    integrator: str | None = None

    def __post_init__(self) -> None:
        if self.step_ms is not None:
            check_number("physics_step_ms", self.step_ms, low=0.1, high=20.0, unit="ms")
        if self.integrator is not None:
            check_choice("integrator", self.integrator, list(INTEGRATORS))

    def frame_skip(self, spec) -> int:
        """Physics steps per control step of robot ``spec`` (the spec's own without ``step_ms``)."""
        if self.step_ms is None:
            return int(spec.frame_skip)
        period_ms = spec.control_dt_s * 1e3
        n = round(period_ms / self.step_ms)
        if n < 1 or abs(n * self.step_ms - period_ms) > 1e-6 * period_ms:
            whole = ", ".join(f"{period_ms / k:g}" for k in range(1, 21)
                              if period_ms / k >= 0.1 and abs(period_ms / k * 1e3 - round(period_ms / k * 1e3)) < 1e-6)
            raise ConfigError(f"physics_step_ms = {self.step_ms:g} ms does not divide the {spec.name}'s control period "
                              f"of {period_ms:g} ms; allowed: the period over a whole number, e.g. {whole} ms")
        return int(n)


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


@dataclass(frozen=True, kw_only=True)
class Start:
    """The commands a walk starts with: ``speed`` (stride scale: 1 nominal, 0 stand, < 0 backwards), ``turn``
    (-1..1, > 0 left) and a world heading to hold by steering (deg, 0 = +x; None: none, ``turn`` instead)."""

    speed: float = 1.0
    turn: float = 0.0
    heading_deg: float | None = None

    def __post_init__(self) -> None:
        from scpg.robot.control.pattern import Command

        Command(self.speed, self.turn)
        if self.heading_deg is not None:
            check_number("heading_deg", self.heading_deg, low=-3600.0, high=3600.0, unit="deg")
            if self.turn:                    # a held heading steers: the turn would be ignored, and reported
                raise ConfigError(f"turn = {self.turn:g} and heading_deg = {self.heading_deg:g} are exclusive: a held "
                                  "heading makes its own turn; allowed: one of them")


def check_turnable(spec, turn_field: str, turn: float, heading_field: str, heading_deg: float | None) -> None:
    """Refuse a turn or a held heading for a planar robot (a boom keeps it in its plane: it cannot obey them)."""
    if not spec.planar:
        return
    if turn:
        raise ConfigError(f"{turn_field} = {turn:g}: the {spec.name} is planar (on a boom) and cannot turn; "
                          "allowed: 0")
    if heading_deg is not None:
        raise ConfigError(f"{heading_field} = {heading_deg:g}: the {spec.name} is planar (on a boom) and cannot "
                          "steer to a heading; allowed: none")


@dataclass(frozen=True, kw_only=True)
class WalkPlan:
    """One closed-loop walk as a record of records: the body, the world, the controller, the camera (None: no
    video), the physics step, the pacing, the robot time (s), the commands at the start and during the walk (``schedule``,
    :func:`~scpg.robot.control.pattern.parse_commands`), and the fall guard (:data:`FALL_GUARDS`).

    Each part is checked by its own record; the plan checks what needs the robot (its gaits, its top speed,
    the phase rule of a gait switch) once, here. A study varies a path of it (:func:`with_path`,
    ``"body.payload_kg"``); :meth:`scpg.robot.config.WalkConfig.plan` builds one from the command line's flags.
    """

    body: Body = Body()
    world: World = World()
    controller: ControllerConfig = ControllerConfig()
    physics: Physics = Physics()
    camera: Camera | None = None
    pacing: Pacing = Pacing()
    duration_s: float = 10.0
    start: Start = Start()
    schedule: str = ""
    fall_guard: str = "off"

    def __post_init__(self) -> None:
        from scpg.robot.control.config import check_phase_rule
        from scpg.robot.control.pattern import parse_commands
        from scpg.robot.specs import robot_spec

        spec = robot_spec(self.body.model)
        self.physics.frame_skip(spec)                        # the physics step divides the control period
        top = spec.max_speed
        check_number(f"speed (of the {spec.name})", self.start.speed, low=-top, high=top)
        controller = self.controller.resolved(spec)          # the robot's gait, mapping, the phase rule
        check_turnable(spec, "turn", self.start.turn, "heading_deg", self.start.heading_deg)
        for _, changes in parse_commands(self.schedule):
            check_turnable(spec, "commands turn", changes.get("turn", 0.0), "commands heading", changes.get("heading"))
            if "speed" in changes:
                check_number(f"commands speed (of the {spec.name})", changes["speed"], low=-top, high=top)
            if "gait" in changes:
                check_choice(f"commands gait (of the {spec.name})", changes["gait"], list(spec.gait_names))
                check_phase_rule(controller.mapping, gait_switch=changes["gait"])
        check_choice("fall_guard", self.fall_guard, list(FALL_GUARDS))
        check_number("duration_s", self.duration_s, low=0.05, high=86_400.0)
        if self.world.course is not None:
            course_layout(self.world.course, spec.name)       # the course has a stride for this robot

    @property
    def seed(self) -> int:
        """The run's seed: the network's draws and the reset noise (the controller's)."""
        return self.controller.seed


def with_path(record, path: str, value):
    """``record`` with the field at a dotted ``path`` (``"body.payload_kg"``, ``"controller.sensors.rate_hz"``)
    replaced by ``value``, every record on the way rebuilt (and checked); an unknown name lists the allowed."""
    return _with_path(record, path, value, path)


def _with_path(record, rest: str, value, path: str):
    head, _, rest = rest.partition(".")
    names = [f.name for f in fields(record)] if record is not None and hasattr(record, "__dataclass_fields__") else []
    if head not in names:
        raise ConfigError(f"path = {path!r}: {head!r} is not a field of {type(record).__name__}; allowed: "
                          f"{', '.join(names) or 'none (not a record)'}")
    return replace(record, **{head: _with_path(getattr(record, head), rest, value, path) if rest else value})


class FootSensors:
    """The FSRs under the feet: foot forces (N, one per leg) -> the one reading (V), the mean of ``feet``'s voltages."""

    def __init__(self, fsr: FSRModel, leg_names: tuple[str, ...], feet: tuple[str, ...] | None = None):
        feet = tuple(feet) if feet else tuple(leg_names)
        if len(set(feet)) < len(feet):
            raise ConfigError(f"sensor_feet = {','.join(feet)!r} names a leg twice; allowed: each leg once")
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
