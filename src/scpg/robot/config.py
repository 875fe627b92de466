"""What a walk and a robot study are asked to do: light records the command line reads its defaults from.

Nothing here imports MuJoCo or a simulator, so that ``scpg robot --help`` starts at once.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from scpg.backends.registry import backends_with
from scpg.errors import check_choice, check_number
from scpg.flags import option
from scpg.robot.compose import COURSES, FALL_GUARD_FALLS, FALL_GUARD_WINDOW_S, FALL_GUARDS, INTEGRATORS  # noqa: F401 - FALL_GUARDS re-exported
from scpg.robot.control.config import LOCK_GUARDS


def _robot_names() -> tuple[str, ...]:
    """The robots a help line lists: those whose specs load (a broken plug-in does not take --help down)."""
    from scpg.robot.specs import working_robots

    return working_robots()


def _spec(name: str):
    from scpg.robot.specs import robot_spec

    return robot_spec(name)


def legs_list(text: str | None) -> tuple[str, ...] | None:
    """``"LF,RH"`` -> ``("LF", "RH")``; empty or None -> None (all legs); an empty item or a leg named twice is one
    line naming ``sensor_feet``."""
    from scpg.flags import comma_items

    return comma_items("sensor_feet", text, "legs") if text and text.strip() else None

#: The built-in robots (:func:`scpg.robot.specs.robot_names` lists every registered one).
ROBOT_NAMES = ("quadruped", "hexapod", "biped", "ant")



#: Network presets a walk can run (the full sCPG; docs/model.md): the graded ``paper`` and the earlier ones.
NETWORK_PRESETS = ("paper", "paper-v3", "paper-v2", "paper-v1")

#: Conditions ``scpg robot-adapt`` can vary: the :class:`WalkConfig` field, its unit and its path in the
#: :class:`~scpg.robot.compose.WalkPlan` the walk varies.
CONDITIONS = {"payload": ("payload_kg", "kg"), "slope": ("slope_deg", "deg"), "friction": ("friction", ""),
              "roughness": ("roughness_m", "m")}
CONDITION_PATHS = {"payload": "body.payload_kg", "slope": "world.slope_deg", "friction": "world.friction",
                   "roughness": "world.roughness_m"}
#: The values of each condition when none are given.
DEFAULT_VALUES = {"payload": (0.0, 1.0, 2.0, 4.0), "slope": (0.0, -10.0, 10.0), "friction": (1.0, 0.5, 0.25),
                  "roughness": (0.0, 0.02, 0.05)}


#: The controller's flags that a simulated walk (:class:`WalkConfig`) and a live session
#: (:class:`~scpg.robot.hardware.live.LiveConfig`) share: each is declared here once (default and help),
#: and :func:`controller_config` turns them into the one :class:`~scpg.robot.control.config.ControllerConfig`.
CONTROLLER_FLAGS = {
    "backend": ("native", option(
        lambda: f"network simulator, one that streams: {', '.join(backends_with(streams=True))}")),
    "lock_guard": ("reset", option(
        f"when the rhythm is lost (no A/B switch for 500 ms): {', '.join(LOCK_GUARDS)} (docs/robots.md)")),
    "mapping": (None, option(
        "gait mapping: phase (any gait, switchable) or drive (two anti-phase groups); default per robot: ant "
        "drive, the others phase (docs/robots.md)")),
    "sensor_gain": (1.0, option(
        "conditioning of the FSR reading before Ref: V = offset + gain x FSR, clipped to 0-5 V (1: the paper's "
        "direct reading; < 0: load lowers the frequency; docs/robots.md)")),
    "sensor_offset_v": (0.0, option("the conditioning's offset in V", metavar="V")),
    "preset": ("paper", option(f"network preset: {', '.join(NETWORK_PRESETS)} (docs/model.md)")),
    "reflexes": ("none", option(
        "per-leg feedback on the rhythm: none (the sCPG alone), load (load and touch-down rules) or full "
        "(load plus the stumble rule); docs/robots.md, 'Reflexes'")),
    "board_latency_ms": (0.0, option(
        "a board in the loop, as timing: every Ref rate sent and every spike read arrives this many ms late, in "
        "whole network ticks (0: no board; docs/spinnaker.md)", metavar="MS")),
    "board_jitter_ms": (0.0, option(
        "and up to this many ms more, drawn per packet from --seed (packets keep their order)", metavar="MS")),
}


def controller_field(name: str):
    """The dataclass field of shared controller flag ``name`` (:data:`CONTROLLER_FLAGS`)."""
    default, metadata = CONTROLLER_FLAGS[name]
    return field(default=default, metadata=metadata)


def controller_config(*, preset: str = "paper", backend: str = "native", seed: int = 1, gait: str | None = None,
                      mapping: str | None = None, lock_guard: str = "reset", time_scale: float | None = None,
                      sensor_gain: float = 1.0, sensor_offset_v: float = 0.0, reflexes: str = "none",
                      sensor_feet: tuple[str, ...] | None = None, sensor_rate_hz: float = 100.0,
                      open_loop_voltage_v: float | None = None, keep_spikes: bool = True,
                      build_network: bool = True, board_latency_ms: float = 0.0, board_jitter_ms: float = 0.0,
                      feedback: str = "none"):
    """The :class:`~scpg.robot.control.config.ControllerConfig` of the controller flags (option values, checked
    here once; ``build_network`` False leaves the preset's network unbuilt, for a check alone)."""
    from scpg.model.presets import preset as make_preset
    from scpg.robot.control.config import ControllerConfig, SensorChain, feedback_parameters, reflex_parameters
    from scpg.robot.control.config import lock_guard as make_guard
    from scpg.sensors.fsr import SensorConditioning

    check_choice("preset", preset, list(NETWORK_PRESETS))
    sensors = SensorChain(conditioning=SensorConditioning(sensor_gain, sensor_offset_v), feet=sensor_feet,
                          rate_hz=sensor_rate_hz, open_loop_voltage_v=open_loop_voltage_v)
    return ControllerConfig(network=None if preset == "paper" or not build_network else make_preset(preset),
                            backend=backend, seed=seed, gait=gait, mapping=mapping, guard=make_guard(lock_guard),
                            time_scale=time_scale, sensors=sensors, keep_spikes=keep_spikes,
                            reflexes=reflex_parameters(reflexes), board_latency_ms=board_latency_ms,
                            board_jitter_ms=board_jitter_ms, leg_feedback=feedback_parameters(feedback))


#: A walk's robot time when neither ``--duration-s`` nor a course sets it, s.
DEFAULT_DURATION_S = 10.0


@dataclass(frozen=True)
class WalkConfig:
    """One closed-loop walk (units in the names). ``open_loop_voltage_v`` fixes the sensor (open loop).

    A rough floor (``roughness_m`` > 0) is drawn from ``seed``, like the network. ``gait`` (default:
    the robot's), ``speed``, ``turn`` and ``heading_deg`` (held by steering) are the commands at the
    start; ``commands`` changes them during the walk (:func:`scpg.robot.control.pattern.parse_commands`).
    ``mapping`` (``phase`` or ``drive``; default the robot's) chooses the gait mapping.
    ``sensor_gain`` and ``sensor_offset_v`` condition the FSR reading before the Ref mapping
    (:class:`~scpg.sensors.fsr.SensorConditioning`; 1 and 0 V: the paper's direct reading).
    ``preset`` names the network (:data:`NETWORK_PRESETS`). ``board_latency_ms`` and ``board_jitter_ms`` put a
    board in the loop, as timing (:class:`~scpg.robot.control.controller.BoardLink`; 0: none).
    """

    model: str = field(default="quadruped", metadata=option(
        lambda: f"robot: {', '.join(_robot_names())} (ant is Gymnasium's Ant-v5)"))
    duration_s: float | None = field(default=None, metadata=option(
        "robot time in s (default 10; with --course, the course's own, so that every segment is walked)"))
    seed: int = field(default=1, metadata=option("network and reset-noise seed"))
    payload_kg: float = field(default=0.0, metadata=option("mass added to the body, kg"))
    friction: float | None = field(default=None, metadata=option(
        "floor sliding friction coefficient (default: the model's)"))
    slope_deg: float = field(default=0.0, metadata=option("uphill (+) or downhill (-) slope along +x, degrees"))
    roughness_m: float = field(default=0.0, metadata=option(
        "rough floor: RMS height in m of a random height field drawn from --seed"))
    course: str | None = field(default=None, metadata=option(
        lambda: "a course along +x in the robot's strides, instead of --friction/--slope-deg/--roughness-m: " + "; ".join(
            f"{n} ({c.description}; walk it --duration-s {c.duration_s:g})" for n, c in COURSES.items())
        + " (docs/robots.md, 'Courses')", metavar="NAME"))
    physics_step_ms: float | None = field(default=None, metadata=option(
        lambda: "MuJoCo's step in ms, a whole fraction of the control period (default per robot: " + ", ".join(
            f"{n} {_spec(n).timestep_s * 1e3:g}" for n in _robot_names()) + "; docs/robots.md, 'The physics step')",
        metavar="MS"))
    integrator: str | None = field(default=None, metadata=option(
        lambda: f"MuJoCo's integrator: {', '.join(INTEGRATORS)} (default: the model's own, implicitfast; the ant's "
        "RK4)"))
    open_loop_voltage_v: float | None = field(default=None, metadata=option(
        "ignore the feet and drive Ref at this sensor voltage (open loop)", flag="--open-loop-voltage", metavar="V"))
    time_scale: float | None = field(default=None, metadata=option(
        lambda: "robot s per network s (default per robot: " + ", ".join(
            f"{n} {_spec(n).time_scale:g}" for n in _robot_names()) + "; docs/robots.md)"))
    sensor_rate_hz: float = field(default=100.0, metadata=option("FSR sample rate in Hz"))
    video: bool = field(default=False, metadata=option("skip the video (fastest)", negate="--no-video"))
    video_fps: float = field(default=25.0, metadata=option("video frames per s of robot time"))
    width: int = field(default=480, metadata=option("video width in pixels"))
    height: int = field(default=360, metadata=option("video height in pixels"))
    realtime: bool = field(default=False, metadata=option("pace against the wall clock; report missed deadlines"))
    backend: str = controller_field("backend")
    sensor_feet: tuple[str, ...] | None = field(default=None, metadata=option(
        "comma-separated legs whose FSR voltages are averaged into Ref (default: all legs)", parse=legs_list))
    lock_guard: str = controller_field("lock_guard")
    gait: str | None = field(default=None, metadata=option(
        lambda: "gait: " + "; ".join(f"{n} {', '.join(_spec(n).gait_names)}" for n in _robot_names())
        + " (default: the first of the robot's)"))
    speed: float = field(default=1.0, metadata=option(
        "stride scale, -1.5 to 1.5 (the biped to 1.25): 1 nominal, 0 stand, < 0 backwards"))
    turn: float = field(default=0.0, metadata=option(
        "-1 to 1: > 0 turns left (counter-clockwise), by shorter left and longer right strides"))
    heading_deg: float | None = field(default=None, metadata=option(
        "hold this world heading (deg, 0 = +x) by steering, instead of --turn"))
    commands: str = field(default="", metadata=option(
        "commands during the walk, 'T:key=value,...;...' at robot times T (s); keys speed, turn, heading (deg or "
        "none), gait, stop; e.g. '4:turn=0.5;8:turn=-0.5;12:stop;14:speed=1,gait=walk'", metavar="SCHEDULE"))
    mapping: str | None = controller_field("mapping")
    sensor_gain: float = controller_field("sensor_gain")
    sensor_offset_v: float = controller_field("sensor_offset_v")
    preset: str = controller_field("preset")
    fall_guard: str = field(default="off", metadata=option(
        f"after {FALL_GUARD_FALLS} falls within {FALL_GUARD_WINDOW_S:g} s: stand (drive 0, every foot down) for the "
        "rest of the walk, or off (keep walking); docs/robots.md"))
    reflexes: str = controller_field("reflexes")
    board_latency_ms: float = controller_field("board_latency_ms")
    board_jitter_ms: float = controller_field("board_jitter_ms")
    feedback: str = field(default="none", metadata=option(
        "per-leg feedback inside the network: none, spiking-legs (each leg's FSR drives its own Poisson "
        "population, and a stumble detector of spikes lifts that leg's swing) or spiking-load (those, and a load "
        "population of spikes that straightens the legs under a payload); with --reflexes none; docs/model.md, "
        "'Per-leg feedback in spikes'"))

    def plan(self, build_network: bool = True):
        """This walk as a record of records (:class:`~scpg.robot.compose.WalkPlan`): the body, the world (its rough
        floor drawn from ``seed``, like the network), the controller with its sensor chain, the camera (with
        ``video``), the pacing, the start's commands and the schedule. ``build_network`` False: the preset's
        network left unbuilt (a check alone)."""
        from scpg.robot.compose import Body, Camera, Pacing, Physics, Start, WalkPlan, World

        return WalkPlan(body=Body(model=self.model, payload_kg=self.payload_kg),
                        world=World(friction=self.friction, slope_deg=self.slope_deg, roughness_m=self.roughness_m,
                                    seed=self.seed, course=self.course),
                        controller=self.controller(build_network),
                        physics=Physics(step_ms=self.physics_step_ms, integrator=self.integrator),
                        camera=Camera(fps=self.video_fps, width=self.width, height=self.height) if self.video else None,
                        pacing=Pacing(realtime=self.realtime), duration_s=self.walk_duration_s,
                        start=Start(speed=self.speed, turn=self.turn, heading_deg=self.heading_deg),
                        schedule=self.commands, fall_guard=self.fall_guard)

    @property
    def walk_duration_s(self) -> float:
        """The robot time this walk lasts, s: ``duration_s``, else the course's own, else 10 s."""
        if self.duration_s is not None:
            return self.duration_s
        return COURSES[self.course].duration_s if self.course in COURSES else DEFAULT_DURATION_S

    def controller(self, build_network: bool = True):
        """The walk's :class:`~scpg.robot.control.config.ControllerConfig` (:func:`controller_config`)."""
        return controller_config(preset=self.preset, backend=self.backend, seed=self.seed, gait=self.gait,
                                 mapping=self.mapping, lock_guard=self.lock_guard, time_scale=self.time_scale,
                                 sensor_gain=self.sensor_gain, sensor_offset_v=self.sensor_offset_v,
                                 reflexes=self.reflexes, sensor_feet=self.sensor_feet,
                                 sensor_rate_hz=self.sensor_rate_hz, open_loop_voltage_v=self.open_loop_voltage_v,
                                 build_network=build_network, board_latency_ms=self.board_latency_ms,
                                 board_jitter_ms=self.board_jitter_ms, feedback=self.feedback)

    def __post_init__(self) -> None:
        check_number("seed", self.seed, low=0, high=2**32 - 1, integer=True)
        check_number("video_fps", self.video_fps, low=1.0, high=120.0)        # checked with or without the video
        check_number("width", self.width, low=16, high=4096, integer=True)
        check_number("height", self.height, low=16, high=4096, integer=True)
        self.plan(build_network=False)          # every part checked by its record, the rest by the plan, once
