"""The controller's records: what the sCPG controller of one robot is asked to be, whole and typed.

:class:`ControllerConfig` holds the network, the backend, the gait and its mapping, the clocks,
the sensor chain (:class:`SensorChain`), the lock-up guard (:class:`LockGuard`) and the per-leg
reflexes (:class:`ReflexParameters`). A simulated walk (:mod:`scpg.robot.simulation.env`) and a live
session (:mod:`scpg.robot.hardware.live`) build the same record and call :meth:`ControllerConfig.resolved`
with the robot's spec, which fills what the config leaves to the robot and checks the phase rule
(:func:`check_phase_rule`) once.

This module imports nothing of ``scpg.robot`` outside ``scpg.robot.control``: the controller knows no
body, world or port (docs/architecture.md, the never ``Control -> Robot``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Protocol

from scpg.backends.registry import backends_with
from scpg.errors import ConfigError, check_choice, check_number
from scpg.model.leg_feedback import LegFeedback
from scpg.model.network import Network
from scpg.sensors.fsr import FSRModel, SensorConditioning
from scpg.sensors.mapping import SensorMapping, check_voltage

#: ``GaitParameters.mapping`` and ``ControllerConfig.mapping`` values: ``phase`` (any gait from the network
#: phase, switchable online) or ``drive`` (two anti-phase groups from the normalised drive).
MAPPINGS = ("phase", "drive")
#: ``lock_guard`` values: the guard's recovery action, or ``off`` (:class:`LockGuard`).
LOCK_GUARDS = ("reset", "clamp", "off")
#: ``reflexes`` values: which per-leg rules run (:mod:`scpg.robot.control.reflexes`).
REFLEX_MODES = ("none", "load", "full")
#: ``--feedback`` values: ``none``, ``spiking-legs`` (each leg's sensor and stumble detector in the network,
#: :mod:`scpg.model.leg_feedback`) or ``spiking-load`` (those and the body's load population).
FEEDBACK_MODES = ("none", "spiking-legs", "spiking-load")


def streaming_backends() -> list[str]:
    """Backends that declare a streaming session (``capabilities.streams``): those a controller can drive."""
    return backends_with(streams=True)


def check_streaming(backend: str) -> str:
    """``backend`` if it streams; only its own entry is loaded (the list of those that do is made for the
    refusal alone), so that a broken plug-in that nobody named never loads on a walk."""
    from scpg.backends.registry import REGISTRY

    spec = REGISTRY.get(backend) if isinstance(backend, str) else None
    if spec is None or not spec.capabilities.streams:
        check_choice("backend", backend, streaming_backends())
    return backend


def check_phase_rule(mapping: str, *, reflexes: str | None = None, gait: str | None = None,
                     gait_switch: str | None = None, two_group_gaits: tuple[str, ...] = ()) -> None:
    """The one rule of the two mappings: the reflexes (``reflexes``, their mode other than ``none``) and an
    online gait switch (``gait_switch``, the gait switched to) need ``phase``, and the ``drive`` mapping walks
    only the two-group gaits (``two_group_gaits``). A breach is one line."""
    if mapping == "phase":
        return
    if reflexes not in (None, "none"):
        raise ConfigError(f"reflexes = {reflexes!r} needs mapping = 'phase' (--mapping phase); allowed with the "
                          "drive mapping: 'none'")
    if gait_switch is not None:
        raise ConfigError(f"commands gait = {gait_switch!r}: a gait switch needs mapping = 'phase' (--mapping phase)")
    if gait is not None and two_group_gaits and gait not in two_group_gaits:
        raise ConfigError(f"gait = {gait!r} needs mapping = 'phase' (--mapping phase); the drive mapping has only "
                          f"the two-group gaits: {', '.join(two_group_gaits)}")


@dataclass(frozen=True)
class LockGuard:
    """What the controller does when the rhythm is lost: no A/B switch for ``lost_after_ms`` of network time.

    A lost rhythm freezes the legs (one group held in swing, or none), and a robot whose loaded
    feet keep the sensor high can stay locked. ``action``:

    ``reset``  the network's state goes back to its initial state (voltages, currents, spikes in
               flight; the clock, synapses and Poisson streams go on); sessions that cannot reset clamp;
    ``clamp``  Ref is held at 0 Hz (the 0 V safe sensor value) for ``clamp_ms``.

    A recovery that does not take (the rhythm is lost again within ``relock_ms`` of it: a reset can
    put the network straight back into the lock that the sensor holds it in, after a switch or two)
    escalates: the next event resets *and* clamps, for ``clamp_ms`` doubled at every further
    failure, up to ``max_clamp_ms``. A loss later than ``relock_ms`` after the last recovery starts
    again at the guard's own action.

    Each event is reported (``SCPGController.lockups``) with its time, what was locked, the
    action and its escalation ``level`` (0: the guard's own action).
    """

    lost_after_ms: float = 500.0
    action: str = "reset"
    clamp_ms: float = 300.0
    max_clamp_ms: float = 2400.0
    relock_ms: float = 2000.0

    def __post_init__(self) -> None:
        check_number("lost_after_ms", self.lost_after_ms, low=50.0, high=1e6, unit="ms")
        check_choice("lock action", self.action, ["reset", "clamp"])
        check_number("clamp_ms", self.clamp_ms, low=1.0, high=1e5, unit="ms")
        check_number("max_clamp_ms", self.max_clamp_ms, low=self.clamp_ms, high=1e6, unit="ms")
        check_number("relock_ms", self.relock_ms, low=0.0, high=1e6, unit="ms")

    def recovery(self, level: int, can_reset: bool) -> tuple[bool, float]:
        """``(reset, clamp_ms)`` for escalation ``level`` (0: ``action``; >= 1: reset where the session can,
        and clamp ``clamp_ms * 2**(level - 1)``, at most ``max_clamp_ms``)."""
        if level == 0:
            return (True, 0.0) if self.action == "reset" and can_reset else (False, self.clamp_ms)
        return can_reset, min(self.max_clamp_ms, self.clamp_ms * 2.0 ** (level - 1))


def lock_guard(action: str) -> LockGuard | None:
    """The guard for a ``lock_guard`` option value: ``reset``, ``clamp`` or ``off`` (no guard)."""
    check_choice("lock_guard", action, list(LOCK_GUARDS))
    return None if action == "off" else LockGuard(action=action)


#: Most latency and jitter (ms) a board link may be given.
MAX_BOARD_DELAY_MS = 10_000.0


@dataclass(frozen=True)
class LoopTiming:
    """The loop's clocks: ``time_scale`` robot s per network s; ``sensor_rate_hz`` FSR samples per robot s.

    ``board_latency_ms`` and ``board_jitter_ms`` (ms of robot time, the wall clock of a live robot) model the
    link to a board that runs the network in real time (:class:`~scpg.robot.control.controller.BoardLink`):
    every rate the controller sends and every spike it reads is delayed by the latency plus up to the
    jitter (seeded), in whole network ticks. Both 0 (the default): no link, the loop of a network in the
    controller's own process.
    """

    time_scale: float = 1.0
    sensor_rate_hz: float = 100.0
    board_latency_ms: float = 0.0
    board_jitter_ms: float = 0.0

    def __post_init__(self) -> None:
        check_number("time_scale", self.time_scale, low=0.01, high=100.0)
        check_number("sensor_rate_hz", self.sensor_rate_hz, low=0.1, high=100_000.0)
        check_board_delays(self.board_latency_ms, self.board_jitter_ms)

    @property
    def board_link(self) -> bool:
        """Whether the loop goes through a board link (a latency or a jitter)."""
        return self.board_latency_ms > 0.0 or self.board_jitter_ms > 0.0


def check_board_delays(latency_ms: float, jitter_ms: float) -> None:
    """A board link's latency and jitter: ms, each in [0, :data:`MAX_BOARD_DELAY_MS`]."""
    check_number("board_latency_ms", latency_ms, low=0.0, high=MAX_BOARD_DELAY_MS, unit="ms")
    check_number("board_jitter_ms", jitter_ms, low=0.0, high=MAX_BOARD_DELAY_MS, unit="ms")


@dataclass(frozen=True, kw_only=True)
class ReflexParameters:
    """The per-leg rules' parameters (:mod:`scpg.robot.control.reflexes`; units in the names, cycle fractions
    where none). ``stumble``: the stumble rule on."""

    load_share: float = 1.5
    hold_window: float = 0.08
    hold_max: float = 0.1
    tegotae_per_s: float = 0.6
    return_tau_s: float = 0.4
    load_extension: float = 0.1
    weight_tau_s: float = 1.0
    attitude_gain: float = 0.5
    attitude_max: float = 0.12
    attitude_tau_s: float = 2.0
    stumble: bool = True
    stumble_load: float = 0.25
    stumble_window: tuple[float, float] = (0.15, 0.75)
    stumble_rise_s: float = 0.02
    stumble_decay_s: float = 0.25
    stumble_lift: float = 0.5
    stumble_retract: float = 0.1

    def __post_init__(self) -> None:
        check_number("reflexes.load_share", self.load_share, low=0.0, high=10.0)
        check_number("reflexes.hold_window", self.hold_window, low=0.0, high=0.5)
        check_number("reflexes.hold_max", self.hold_max, low=0.0, high=0.5)
        check_number("reflexes.tegotae_per_s", self.tegotae_per_s, low=0.0, high=100.0, unit="1/s")
        check_number("reflexes.return_tau_s", self.return_tau_s, low=0.01, high=100.0, unit="s")
        check_number("reflexes.load_extension", self.load_extension, low=0.0, high=0.5)
        check_number("reflexes.weight_tau_s", self.weight_tau_s, low=0.01, high=100.0, unit="s")
        check_number("reflexes.attitude_gain", self.attitude_gain, low=0.0, high=10.0, unit="1/rad")
        check_number("reflexes.attitude_max", self.attitude_max, low=0.0, high=0.5)
        check_number("reflexes.attitude_tau_s", self.attitude_tau_s, low=0.01, high=1000.0, unit="s")
        check_number("reflexes.stumble_load", self.stumble_load, low=0.0, high=10.0)
        lo, hi = self.stumble_window
        check_number("reflexes.stumble_window start", lo, low=0.0, high=1.0)
        check_number("reflexes.stumble_window end", hi, low=lo, high=1.0)
        check_number("reflexes.stumble_rise_s", self.stumble_rise_s, low=1e-4, high=10.0, unit="s")
        check_number("reflexes.stumble_decay_s", self.stumble_decay_s, low=1e-3, high=10.0, unit="s")
        check_number("reflexes.stumble_lift", self.stumble_lift, low=0.0, high=5.0)
        check_number("reflexes.stumble_retract", self.stumble_retract, low=0.0, high=2.0)


#: The stumble response the spiking legs drive (the stumble rule's rise, decay, lift and retract; every other rule
#: off: no load rule, no touch-down rule, no posture): the detectors' spikes decide when it rises.
SPIKING_LEGS_RESPONSE = ReflexParameters(hold_window=0.0, tegotae_per_s=0.0, load_extension=0.0, attitude_gain=0.0,
                                         stumble=True)


def feedback_parameters(mode: str) -> LegFeedback | None:
    """The per-leg circuit of a ``--feedback`` value (:data:`FEEDBACK_MODES`): None for ``none``."""
    check_choice("feedback", mode, list(FEEDBACK_MODES))
    return None if mode == "none" else LegFeedback(load=mode == "spiking-load")


def reflex_parameters(mode: str) -> ReflexParameters | None:
    """The parameters of a ``--reflexes`` value: None for ``none``."""
    check_choice("reflexes", mode, list(REFLEX_MODES))
    if mode == "none":
        return None
    return ReflexParameters(stumble=mode == "full")


@dataclass(frozen=True, kw_only=True)
class SensorChain:
    """FSR -> conditioning -> rate map: each foot's force (N) becomes an FSR voltage (:class:`FSRModel`), the
    voltages of ``feet`` are averaged into one reading, :class:`SensorConditioning` turns it into the voltage
    Ref is given, and :class:`SensorMapping` into Ref's rate (Hz).

    ``fsr``: None sizes the FSRs for the robot's nominal stance load. ``feet``: the legs averaged into
    the one reading (None: all). ``rate_hz``: samples per s of robot time. ``open_loop_voltage_v``:
    ignore the feet and give Ref this voltage (V).
    """

    fsr: FSRModel | None = None
    conditioning: SensorConditioning = SensorConditioning()
    mapping: SensorMapping = SensorMapping()
    feet: tuple[str, ...] | None = None
    rate_hz: float = 100.0
    open_loop_voltage_v: float | None = None

    def __post_init__(self) -> None:
        check_number("sensor_rate_hz", self.rate_hz, low=0.1, high=100_000.0, unit="Hz")
        if self.open_loop_voltage_v is not None:
            check_voltage(self.open_loop_voltage_v, "open_loop_voltage_v")


class RobotDefaults(Protocol):
    """What :meth:`ControllerConfig.resolved` reads of a robot (a :class:`~scpg.robot.specs.RobotSpec` is one)."""

    name: str
    gait: str
    time_scale: float

    @property
    def gait_names(self) -> tuple[str, ...]: ...

    @property
    def gait_parameters(self): ...


@dataclass(frozen=True, kw_only=True)
class ControllerConfig:
    """The sCPG controller of one robot.

    Attributes
    ----------
    network : the description (None: the calibrated ``paper`` preset).
    backend : a backend that streams (:func:`streaming_backends`). seed : run seed of the network.
    gait : one of the robot's gaits (None: its first). mapping : ``phase`` or ``drive`` (None: the robot's).
    guard : the lock-up guard (None: off).
    time_scale : robot s per network s (None: the robot's).
    sensors : the sensor chain.
    keep_spikes : keep every spike for the walk's record (False for runs of hours).
    drive_tau_s : low-pass of the descending drive, s of robot time.
    reflexes : per-leg feedback on the rhythm (None: the sCPG rhythm alone). It needs each foot's force,
        and the ``phase`` mapping.
    board_latency_ms, board_jitter_ms : a board in the loop, as timing (:class:`LoopTiming`; 0: none).
    leg_feedback : per-leg feedback inside the network (``--feedback spiking-legs``): each leg's sensor, efference
        copy and stumble detector join it (:mod:`scpg.model.leg_feedback`), and the detectors' spikes raise the
        stumble response (:data:`SPIKING_LEGS_RESPONSE`). It needs each foot's FSR voltage, the ``phase``
        mapping, no ``reflexes`` (it brings its own response) and no board link. None: off.
    """

    network: Network | None = None
    backend: str = "native"
    seed: int = 1
    gait: str | None = None
    mapping: str | None = None
    guard: LockGuard | None = field(default_factory=LockGuard)
    time_scale: float | None = None
    sensors: SensorChain = SensorChain()
    keep_spikes: bool = True
    drive_tau_s: float = 0.3
    reflexes: ReflexParameters | None = None
    board_latency_ms: float = 0.0
    board_jitter_ms: float = 0.0
    leg_feedback: LegFeedback | None = None

    def __post_init__(self) -> None:
        if self.leg_feedback is not None:
            if self.reflexes is not None:
                raise ConfigError("feedback = 'spiking-legs' with reflexes is not allowed; allowed: --reflexes none "
                                  "(the spiking legs bring their own stumble response)")
            if self.board_latency_ms or self.board_jitter_ms:
                raise ConfigError("feedback = 'spiking-legs' with a board link is not allowed; allowed: "
                                  "--board-latency-ms 0 --board-jitter-ms 0")
            if self.mapping == "drive":
                raise ConfigError("feedback = 'spiking-legs' with mapping = 'drive' is not allowed; allowed: "
                                  "mapping 'phase' (each leg its own phase)")
        if self.mapping is not None:
            check_choice("mapping", self.mapping, list(MAPPINGS))
        if self.time_scale is not None:
            check_number("time_scale", self.time_scale, low=0.01, high=100.0)
        check_streaming(self.backend)
        check_number("seed", self.seed, low=0, high=2**32 - 1, integer=True)
        check_number("drive_tau_s", self.drive_tau_s, low=0.001, high=100.0, unit="s")
        check_board_delays(self.board_latency_ms, self.board_jitter_ms)

    def resolved(self, spec: RobotDefaults) -> "ControllerConfig":
        """This config with what it leaves to the robot filled from ``spec`` (gait, mapping, time scale),
        its gait checked against the robot's, and the phase rule checked (:func:`check_phase_rule`)."""
        gait = self.gait or spec.gait
        check_choice(f"gait (of the {spec.name})", gait, list(spec.gait_names))
        out = replace(self, gait=gait, mapping=self.mapping or spec.gait_parameters.mapping,
                      time_scale=self.time_scale if self.time_scale is not None else spec.time_scale)
        from scpg.robot.control.gait import GAITS

        check_phase_rule(out.mapping, reflexes=out.reflex_mode, gait=gait, two_group_gaits=tuple(GAITS))
        return out

    @property
    def reflex_mode(self) -> str:
        """The ``--reflexes`` value these reflexes are: ``none``, ``load`` or ``full``."""
        return "none" if self.reflexes is None else "full" if self.reflexes.stumble else "load"

    @property
    def timing(self) -> LoopTiming:
        """The loop's clocks of a resolved config: its time scale (1 where unset), the sensor's rate and the
        board link's latency and jitter."""
        return LoopTiming(1.0 if self.time_scale is None else self.time_scale, self.sensors.rate_hz,
                          self.board_latency_ms, self.board_jitter_ms)
