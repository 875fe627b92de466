"""The sCPG as a leg controller: foot forces in, joint targets out, in lock-step.

Clocks: the physics advances ``dt_s`` per :meth:`SCPGController.step`; the FSR is
sampled at ``sensor_rate_hz`` and held in between; the network (step ``dt`` ms)
is advanced to ``t_robot / time_scale`` after every step, so with ``time_scale = 2``
one second of robot time is half a second of network time. The spikes are kept
(``keep_spikes``) so that the run can be analysed like any other simulation; a live
controller that runs for hours keeps none, and its memory stays flat.

Commands (robot time): :meth:`SCPGController.set_drives` / :meth:`set_command` set the
descending drive of each side (:mod:`scpg.robot.control.pattern`; 0 = stand), low-passed with
``drive_tau_s``; :meth:`set_gait` switches gait online.

A board in the loop (``LoopTiming.board_latency_ms`` / ``board_jitter_ms`` > 0): the network runs as on a
board that keeps its own clock, and everything between it and the controller goes through a
:class:`BoardLink`, a delay line on each path (docs/spinnaker.md).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from scpg.backends.registry import capabilities as get_capabilities
from scpg.backends.registry import get_backend
from scpg.errors import ConfigError
from scpg.instantiation import source_offsets
from scpg.lowering import spike_events
from scpg.model.leg_feedback import LOAD, leg_population, with_leg_feedback
from scpg.model.network import HALF_CENTRE
from scpg.model.presets import paper_network
from scpg.records import to_json
from scpg.results import SimulationResult, SpikeData
from scpg.robot.control.config import (
    SPIKING_LEGS_RESPONSE,
    ControllerConfig,
    LockGuard,
    LoopTiming,
    check_phase_rule,
    lock_guard,
    streaming_backends,
)
from scpg.robot.control.gait import GAITS, GaitParameters, Leg, LegGeometry, MotorFilter, joint_targets
from scpg.robot.control.pattern import Command, DriveFilter, GaitBlend, gait_pattern, leg_side
from scpg.robot.control.reflexes import Reflexes
from scpg.sensors.mapping import check_voltage
from scpg.sensors.schedule import constant

__all__ = ["BoardLink", "ControllerState", "LockGuard", "Proprioception", "LoopTiming", "SCPGController", "gait_legs",
           "lock_guard", "streaming_backends"]

#: Default time (network ms) over which :meth:`SCPGController.set_gait` moves the leg offsets.
GAIT_TRANSITION_MS = 1000.0
#: The spawn key of a board link's jitter stream under the run seed (apart from the network's three streams).
BOARD_JITTER_STREAM = 0xB0A2D


class BoardLink:
    """The link between the controller and a board that runs the network in real time, as timing alone.

    A board (SpiNNaker: 1 ms ticks paced by its own timer) and its host exchange packets: the host sends
    Ref's rate (sPyNNaker's live Poisson control, ``SpynnakerPoissonControlConnection.set_rates``; the
    source core takes a rate as it arrives and uses it from the next tick on) and reads the spikes of A and
    B (``SpynnakerLiveSpikesConnection``: the live packet gatherer sends each tick's spikes once that tick
    ends). Each packet takes ``latency_ms`` plus ``jitter_ms`` times a uniform draw in [0, 1) (seeded) of
    robot time, the wall clock of a live robot, rounded up to whole ticks of ``tick_ms`` (a tick is
    ``dt x time_scale`` ms of robot time: the board paced at the robot's speed). Packets keep their order
    (one link, one host thread): one that would overtake the packet before it arrives with it. So:

    * the rate sent at tick ``T`` takes effect at tick ``T + d`` (the network sees the sensor's rate of
      ``d`` ticks ago), and so does a reset of the lock-up guard (sent the same way; on sPyNNaker a running
      simulation has no live reset, so a real board's guard clamps);
    * the spikes of tick ``s`` reach the controller's motor filter at tick ``s + d``, summed with whatever
      else arrives in that tick (a late packet bunches the ones behind it).

    With no latency and no jitter the link is the identity (the controller then builds none). The spikes
    the network made are kept at their own ticks (the board's record); only the controller reads late.
    """

    def __init__(self, latency_ms: float, jitter_ms: float, tick_ms: float, seed: int, rate_hz: float):
        self.latency_ms, self.jitter_ms, self.tick_ms = float(latency_ms), float(jitter_ms), float(tick_ms)
        self._rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(BOARD_JITTER_STREAM,)))
        self._rate = float(rate_hz)                 # the rate the board's Poisson source has now
        self._commands: deque = deque()             # (tick it takes effect, rate or None for a reset)
        self._last_command = 0                      # the tick the last command takes effect (order kept)
        self._last_spikes = 0                       # the tick the last tick's spikes arrive
        self._arriving: dict[int, list[int]] = {}   # tick -> [A spikes, B spikes] still on their way
        self.resets = 0

    def delay_ticks(self, n: int) -> np.ndarray:
        """The delays of ``n`` packets, whole ticks (rounded up), before their order is kept."""
        ms = np.full(n, self.latency_ms)
        if self.jitter_ms > 0.0:
            ms = ms + self.jitter_ms * self._rng.random(n)
        return np.ceil(ms / self.tick_ms - 1e-9).astype(np.int64)

    def _send(self, tick: int, command) -> None:
        effect = max(self._last_command, tick + int(self.delay_ticks(1)[0]))
        self._last_command = effect
        self._commands.append((effect, command))

    def send_reset(self, tick: int) -> None:
        """The lock-up guard's reset, sent at ``tick``: the board resets when it arrives."""
        self._send(tick, None)

    def exchange(self, session, tick: int, n: int, rate_hz: float, a: tuple[int, int], b: tuple[int, int]):
        """Send ``rate_hz`` at ``tick`` and run the board's ticks ``tick .. tick + n`` (``session``), each at the
        rate in effect then (resets done where they arrive); ``(the chunk of spikes the network made, the A
        and B spike counts per tick that reach the controller in those ticks)``."""
        self._send(tick, float(rate_hz))
        rates = np.full(n, self._rate)
        resets = []
        while self._commands and self._commands[0][0] < tick + n:
            effect, command = self._commands.popleft()
            k = effect - tick
            if command is None:
                resets.append(k)
            else:
                rates[k:] = self._rate = command
        chunks, first = [], 0
        for stop in resets + [n]:
            if stop > first:
                part = rates[first:stop]
                rate = float(part[0]) if np.all(part == part[0]) else part[None, :]
                chunks.append(session.advance(stop - first, rate_hz=rate)[0])
            if stop < n:
                session.reset_state()
                self.resets += 1
            first = stop
        chunk = chunks[0] if len(chunks) == 1 else np.concatenate(chunks)
        count_a = np.add.reduce(chunk[:, a[0]:a[1]], axis=1, dtype=np.int64)
        count_b = np.add.reduce(chunk[:, b[0]:b[1]], axis=1, dtype=np.int64)
        arrive = np.maximum.accumulate(np.maximum(np.arange(tick, tick + n) + self.delay_ticks(n), self._last_spikes))
        self._last_spikes = int(arrive[-1])
        for s in range(n):
            if count_a[s] or count_b[s]:
                got = self._arriving.setdefault(int(arrive[s]), [0, 0])
                got[0] += int(count_a[s])
                got[1] += int(count_b[s])
        read_a, read_b = np.zeros(n, np.int64), np.zeros(n, np.int64)
        for k in range(n):
            got = self._arriving.pop(tick + k, None)
            if got is not None:
                read_a[k], read_b[k] = got
        return chunk, read_a, read_b


@dataclass(frozen=True)
class Proprioception:
    """What the body feels at one control step, beside the FSR reading: each foot's normal force (N, the legs'
    order) and the body's roll (+: left side up) and pitch (+: nose down), rad."""

    forces_n: np.ndarray
    attitude_rad: tuple[float, float] = (0.0, 0.0)
    fsr_voltages_v: np.ndarray | None = None    # each foot's FSR voltage (V): the spiking legs' own sensors


@dataclass(frozen=True)
class ControllerState:
    """What the controller outputs at one moment (robot time ``t_s``, network time ``network_t_ms``).

    Voltages in V (``fsr_voltage_v`` the reading, ``voltage_v`` after the conditioning), Ref's rate
    in Hz; per half-centre group (A, B) the motor drive, phase (rad) and whether it swings; the
    network's phase (rad), the gait and its duty factor, the commanded side drives, each leg's
    phase (rad) and swing, the online CPG frequency (Hz, network time; None before two bursts),
    the lock-ups so far and the step frequency (Hz of robot time). :meth:`to_json` is the
    record ``scpg live`` streams and ``info["scpg"]`` holds.
    """

    t_s: float
    network_t_ms: float
    voltage_v: float
    fsr_voltage_v: float
    ref_rate_hz: float
    drive: dict
    phase_rad: dict
    swing: dict
    network_phase_rad: float
    gait: str
    duty_factor: float
    command_drive: dict
    legs: dict
    cpg_frequency_hz: float | None
    lockups: int
    step_frequency_hz: float | None

    def to_json(self) -> dict:
        return to_json(self, shallow=True)        # every field is JSON already; a Gymnasium step asks for it


class LegChannels:
    """The spiking legs' traffic with the network (``--feedback spiking-legs``, :mod:`scpg.model.leg_feedback`):
    the rate of every source cell each control step (Ref's, each leg's sensor from its FSR voltage, each leg's
    efference copy from its phase), and each leg's stumble detector read from the chunk's spikes."""

    def __init__(self, network, slices: dict, legs: tuple[str, ...], feedback):
        self.feedback = feedback
        offsets = source_offsets(network)
        self._ref = offsets.get(network.sensor_population)      # Ref's cells (None: no sensor population)
        self._sensor_cols = [offsets[leg_population("sensor", n)] for n in legs]
        self._copy_cols = [offsets[leg_population("copy", n)] for n in legs]
        self._detectors = [slices[leg_population("detector", n)] for n in legs]
        self._rates = np.zeros(sum(b - a for a, b in offsets.values()))
        self._load = slices.get(LOAD) if feedback.load else None
        self.load_rate_hz = 0.0          # the load population's rate, low-passed (Hz of network time)
        self.reference_hz = None         # ... over the walk's first reference_s (None: not yet known)
        self._ref_sum, self._ref_s = 0.0, 0.0

    def rates_hz(self, ref_rate_hz: float, mapping, proprio: "Proprioception | None", leg_phase: np.ndarray,
                 duty: float) -> np.ndarray:
        """Every source cell's rate (Hz) for the next chunk: Ref at ``ref_rate_hz``, each leg's sensor at its FSR
        voltage's rate (``mapping``, the Ref map), its copy silent in the swing window of ``leg_phase``."""
        if proprio is None or proprio.fsr_voltages_v is None:
            raise ConfigError("proprio.fsr_voltages_v = None: the spiking legs need each foot's FSR voltage (V) "
                              "every step")
        r, fb = self._rates, self.feedback
        r[:] = 0.0
        if self._ref is not None:
            r[slice(*self._ref)] = ref_rate_hz
        swing = 1.0 - duty
        lo, hi = fb.window
        for k, v in enumerate(proprio.fsr_voltages_v):
            r[slice(*self._sensor_cols[k])] = float(mapping.rate_hz(min(max(float(v), 0.0), 5.0)))
            s = leg_phase[k] / swing if swing > 0 else 1.0
            in_window = leg_phase[k] < swing and lo <= s <= hi
            r[slice(*self._copy_cols[k])] = 0.0 if in_window else fb.copy_rate_hz
        return r

    def load_extension(self, chunk: np.ndarray, dt_s: float, t_s: float, network_dt_ms: float) -> float:
        """Every leg's added depth (fraction of its stance depth) from the load population's spikes in ``chunk``:
        its rate, low-passed over ``load_tau_s`` of robot time, against its rate over the walk's first
        ``reference_s`` (the unloaded body's); 0 without the load population, or before the reference is known."""
        if self._load is None:
            return 0.0
        fb = self.feedback
        a, b = self._load
        rate = float(chunk[:, a:b].sum()) / ((b - a) * chunk.shape[0] * network_dt_ms * 1e-3)
        self.load_rate_hz += (1.0 - math.exp(-dt_s / fb.load_tau_s)) * (rate - self.load_rate_hz)
        if t_s <= fb.reference_s:
            self._ref_sum, self._ref_s = self._ref_sum + rate * dt_s, self._ref_s + dt_s
            return 0.0
        if self.reference_hz is None:
            self.reference_hz = self._ref_sum / self._ref_s if self._ref_s > 0 else 0.0
        if self.reference_hz <= 0.0:
            return 0.0
        rise = self.load_rate_hz / self.reference_hz - 1.0
        return fb.load_extension * min(max(fb.load_gain * rise, 0.0), 2.0)

    def hits(self, chunk: np.ndarray) -> np.ndarray:
        """Each leg's stumble: its detector fired ``hit_spikes`` or more in ``chunk`` (steps, cells + sources)."""
        need = self.feedback.hit_spikes
        return np.array([int(chunk[:, a:b].sum()) >= need for a, b in self._detectors])


class SCPGController:
    """One sCPG network driving the legs of one robot.

    Parameters
    ----------
    legs : the robot's legs.
    config : the controller (:class:`~scpg.robot.control.config.ControllerConfig`): network, backend, seed, the
        gait (required here; :class:`~scpg.robot.simulation.env.SCPGWrapper` fills in the robot's), the guard, the
        sensor chain's conditioning and rate map, open loop. With ``mapping = "drive"`` the gait must be
        a two-group one.
    gait_parameters : motor filter, amplitudes and the mapping (the robot's, with ``config.mapping``).
    timing : time scale and sensor rate.

    One input path: :meth:`step` takes the FSR reading in volts, whether it comes from the simulated
    feet (:class:`~scpg.robot.compose.FootSensors`) or a real sensor (``scpg live``).
    """

    def __init__(self, legs: tuple[Leg, ...], config: ControllerConfig,
                 gait_parameters: GaitParameters = GaitParameters(), timing: LoopTiming = LoopTiming(),
                 nominal_foot_force_n: float | None = None):
        if config.gait is None:
            raise ConfigError("gait = None: the controller needs a gait (the robot's, or --gait)")
        if config.mapping is not None and config.mapping != gait_parameters.mapping:
            gait_parameters = replace(gait_parameters, mapping=config.mapping)
        self.config = config
        self.backend = config.backend                # checked by the record
        self.legs, self.params, self.timing = legs, gait_parameters, timing
        self.keep_spikes = config.keep_spikes
        self._leg_names = tuple(leg.name for leg in legs)
        self._pattern = self._checked_gait(config.gait)
        self.gait = self._pattern.name
        self._sides = np.array([leg_side(n) for n in self._leg_names])
        self._geometry = LegGeometry(legs, gait_parameters)
        self._drive_tau_s = config.drive_tau_s
        self._drive_target = Command().drives()
        self._groups_of: dict[bytes, tuple[str, ...]] = {}     # leg groups per offsets (every control step asks)
        self.network = config.network or paper_network()
        self.leg_feedback = config.leg_feedback
        if self.leg_feedback is not None:
            self.network = with_leg_feedback(self.network, self._leg_names, self.leg_feedback)
        chain = config.sensors
        self.seed, self.mapping, self.conditioning = config.seed, chain.mapping, chain.conditioning
        self.open_loop_voltage_v = chain.open_loop_voltage_v
        self.guard = config.guard
        self.reflexes = None
        if config.reflexes is not None:
            check_phase_rule(gait_parameters.mapping, reflexes=config.reflex_mode)
            if nominal_foot_force_n is None:
                raise ConfigError("reflexes need each foot's nominal stance load (nominal_foot_force_n, N)")
            self.reflexes = Reflexes(config.reflexes, self._leg_names, nominal_foot_force_n)
        if self.leg_feedback is not None:           # the stumble response; the detectors' spikes say when
            if nominal_foot_force_n is None:
                raise ConfigError("spiking legs need each foot's nominal stance load (nominal_foot_force_n, N)")
            self.reflexes = Reflexes(SPIKING_LEGS_RESPONSE, self._leg_names, nominal_foot_force_n)
        self.reset()

    def reset(self) -> None:
        """Start the network and the clocks again from the seed."""
        net = self.network
        self.session = get_backend(self.backend).open(net, [self.seed])
        self._streams = callable(getattr(self.session, "stream", None))   # a chunk in one call (the native engine)
        sl = self.session.slices
        self._a, self._b = (sl[p] for p in HALF_CENTRE)
        if self.leg_feedback is not None:
            self._legs_io = LegChannels(net, sl, self._leg_names, self.leg_feedback)
        self.stumble_hits = np.zeros(len(self.legs), dtype=bool)    # the detectors' verdict, last control step
        self.load_extension = 0.0             # the load population's added leg depth (fraction of stance depth)
        self.motor = MotorFilter(self.params, self._a[1] - self._a[0], self._b[1] - self._b[0], net.dt)
        self.t_s = 0.0
        self.steps_done = 0
        self._next_sample_s = 0.0
        self.voltage_v = 0.0 if self.open_loop_voltage_v is None else self.open_loop_voltage_v
        self.fsr_voltage_v = 0.0
        self._rate_hz = float(self.mapping.rate_hz(self.voltage_v))
        self._given_rate_hz = self._rate_hz
        t = self.timing
        self.link = BoardLink(t.board_latency_ms, t.board_jitter_ms, net.dt * t.time_scale, self.seed,
                              self._rate_hz) if t.board_link else None
        self._events: list[tuple[np.ndarray, np.ndarray]] = []
        self.blend = GaitBlend(self._pattern, self._leg_names)
        self.drive = DriveFilter(self._drive_tau_s, target=self._drive_target)
        self.leg_phase = np.zeros(len(self.legs))
        self._rhythm_at = 0.0                        # the network phase (rad) the last targets were made at
        if self.reflexes is not None:
            self.reflexes.reset()
        self._targets = self._joint_targets(0.0, Proprioception(np.zeros(len(self.legs))))   # at rest: no load
        self.lockups: list[dict] = []
        self._recovered_ms = 0.0
        self._clamp_until_ms = -1.0
        self._escalation = 0

    def _checked_gait(self, name: str):
        pattern = gait_pattern(name)
        pattern.offsets_of(self._leg_names)                  # every leg has an offset
        check_phase_rule(self.params.mapping, gait=pattern.name, two_group_gaits=tuple(GAITS))
        return pattern

    @property
    def groups(self) -> tuple[str, ...]:
        """Each leg's group: ``A``/``B`` for offsets 0 and 1/2 (the half-centre's two groups), else the offset."""
        offsets, _ = self.blend.at(self.network_t_ms)
        key = offsets.tobytes()
        if key not in self._groups_of:
            if len(self._groups_of) > 64:        # a gait switch blends through many offsets: keep it bounded
                self._groups_of.clear()
            self._groups_of[key] = tuple({0.0: HALF_CENTRE[0], 0.5: HALF_CENTRE[1]}.get(round(float(o) % 1.0, 6),
                                                                                        f"{o % 1.0:.3g}")
                                         for o in offsets)
        return self._groups_of[key]

    def set_gait(self, name: str, transition_ms: float = GAIT_TRANSITION_MS) -> None:
        """Switch to gait ``name``, moving the leg offsets over ``transition_ms`` (network ms; phase mapping)."""
        pattern = self._checked_gait(name)
        if pattern.name != self.gait:
            check_phase_rule(self.params.mapping, gait_switch=pattern.name)
        self.blend.switch(pattern, self.network_t_ms, transition_ms)
        self._pattern, self.gait = pattern, pattern.name

    def set_drives(self, left: float, right: float) -> None:
        """The descending drive of the left and right legs (1 nominal stride, 0 stand, < 0 backwards)."""
        self.drive.set(left, right)
        self._drive_target = self.drive.target

    def set_command(self, command: Command) -> None:
        """Speed and turn (:class:`~scpg.robot.control.pattern.Command`) as the two side drives."""
        self.set_drives(*command.drives())

    def stand(self) -> None:
        """Come to the neutral stance and stay there (drive 0 on both sides); the network keeps running."""
        self.set_drives(0.0, 0.0)

    @property
    def duty_factor(self) -> float:
        """The duty factor in use: the gait's (blended while switching) or ``gait_parameters.duty_factor``."""
        if self.params.duty_factor is not None:
            return self.params.duty_factor
        return float(self.blend.at(self.network_t_ms)[1])

    def _joint_targets(self, dt_s: float, proprio: "Proprioception") -> np.ndarray:
        """The joint targets after ``dt_s`` robot s (the reflexes advance by it, on ``proprio``)."""
        drives = self.drive.per_leg(self._sides)
        lift = self.drive.lift_scale
        if self.params.mapping == "drive":
            groups = self.groups
            self.leg_phase = np.array([self.motor.phase_rad(g) / (2.0 * math.pi) for g in groups])
            out = joint_targets(self.legs, groups, self.params, self.motor, drives, lift)
            extra = self._geometry.n_joints - out.size          # abduction joints: held at neutral
            return np.concatenate([out, np.zeros(extra)]) if extra else out
        offsets, _ = self.blend.at(self.network_t_ms)
        turn = self.turn
        if self.reflexes is None:
            if turn:
                targets, self.leg_phase = self._geometry.targets(self.motor.phase, offsets, self.duty_factor, drives,
                                                                 lift, turn=turn)
            else:
                targets, self.leg_phase = self._geometry.targets(self.motor.phase, offsets, self.duty_factor, drives,
                                                                 lift)
            return targets
        phase = self.motor.phase
        step, self._rhythm_at = (phase - self._rhythm_at) / (2.0 * math.pi), phase
        duty = self.duty_factor
        correction = self.reflexes.correct(dt_s, step, self._geometry.leg_phases(phase, offsets), duty,
                                           proprio.forces_n, proprio.attitude_rad,
                                           self.stumble_hits if self.leg_feedback is not None else None)
        if self.load_extension:
            correction = replace(correction, extension=correction.extension + self.load_extension)
        targets, self.leg_phase = self._geometry.targets(phase, offsets, duty, drives, lift, correction, turn)
        return targets

    @property
    def turn(self) -> float:
        """How hard the drives turn now, -1..1 (> 0 left): half the right drive minus the left one."""
        return min(1.0, max(-1.0, 0.5 * (self.drive.right - self.drive.left)))

    def warm_up(self) -> None:
        """Load whatever the session compiles, so that a real-time loop starts on time."""
        self.session.warm_up()

    @property
    def network_t_ms(self) -> float:
        return self.steps_done * self.network.dt

    @property
    def ref_rate_hz(self) -> float:
        """The rate (Hz) Ref was given in the last chunk: the sensor's (:attr:`mapped_rate_hz`), or 0 while the lock-up
        guard clamps it."""
        return self._given_rate_hz

    @property
    def mapped_rate_hz(self) -> float:
        """The rate (Hz) the current sensor reading (or the open-loop voltage) maps to."""
        return self._rate_hz

    def step(self, dt_s: float, reading_v: float | None, proprio: Proprioception | None = None) -> np.ndarray:
        """Advance by ``dt_s`` robot seconds and return the joint targets (rad), ``[hip_0, lift_0, ...]``.

        ``reading_v``: the FSR reading (V, before the conditioning), taken when a sample is due
        (``timing.sensor_rate_hz``); ignored in open loop (it may then be None). ``proprio``: what the body
        feels now (:class:`Proprioception`), which the reflexes read (required with them).
        """
        if self.reflexes is not None and proprio is None:
            raise ConfigError("proprio = None: the reflexes need each foot's force (N) every step "
                              "(Proprioception(forces_n, attitude_rad))")
        self.t_s += dt_s
        self.drive.update(dt_s)
        if self.t_s >= self._next_sample_s:
            if self.open_loop_voltage_v is None:
                check_voltage(reading_v)
                self.fsr_voltage_v = float(reading_v)
                self.voltage_v = self.conditioning.apply(self.fsr_voltage_v)
                self._rate_hz = float(self.mapping.rate_hz(self.voltage_v))
            elif reading_v is not None and math.isfinite(reading_v):   # open loop: the reading kept, not used
                self.fsr_voltage_v = float(reading_v)
            while self._next_sample_s <= self.t_s:
                self._next_sample_s += 1.0 / self.timing.sensor_rate_hz
        due = int(math.floor(self.t_s * 1000.0 / self.timing.time_scale / self.network.dt + 1e-9))
        n = due - self.steps_done
        if n > 0:
            rate = 0.0 if self.network_t_ms < self._clamp_until_ms else self._rate_hz
            self._given_rate_hz = rate
            events = None
            if self.leg_feedback is not None:
                chunk = self.session.advance(n, source_rates_hz=self._legs_io.rates_hz(
                    rate, self.mapping, proprio, self.leg_phase, self.duty_factor))[0]
                self.stumble_hits = self._legs_io.hits(chunk)
                self.load_extension = self._legs_io.load_extension(chunk, dt_s, self.t_s, self.network.dt)
                a0, a1 = self._a
                b0, b1 = self._b
                self.motor.update(np.add.reduce(chunk[:, a0:a1], axis=1, dtype=np.int64),
                                  np.add.reduce(chunk[:, b0:b1], axis=1, dtype=np.int64))
            elif self.link is None and self._streams and (streamed := self.session.stream(n, rate, self._a, self._b)):
                count_a, count_b, *events = streamed     # one compiled call: the draws, the network, counts and lists
                self.motor.update(count_a, count_b)
            elif self.link is None:
                chunk = self.session.advance(n, rate_hz=rate)[0]
                a0, a1 = self._a
                b0, b1 = self._b
                self.motor.update(np.add.reduce(chunk[:, a0:a1], axis=1, dtype=np.int64),
                                  np.add.reduce(chunk[:, b0:b1], axis=1, dtype=np.int64))
            else:                                   # a board: the rate goes, and the spikes come, late
                chunk, count_a, count_b = self.link.exchange(self.session, self.steps_done, n, rate, self._a, self._b)
                self.motor.update(count_a, count_b)
            if self.keep_spikes:
                step, cell = spike_events(chunk) if events is None else events
                if step.size:
                    self._events.append((step + self.steps_done, cell))
            self.steps_done = due
            self._check_rhythm()
        self._targets = self._joint_targets(dt_s, proprio)
        return self._targets

    def _check_rhythm(self) -> None:
        """The lock-up guard: no A/B switch for ``lost_after_ms`` -> report and recover (see :class:`LockGuard`)."""
        g = self.guard
        if g is None:
            return
        now = self.network_t_ms
        last = self.motor.onsets_ms[-1] if self.motor.onsets_ms else 0.0
        if now - max(last, self._recovered_ms) <= g.lost_after_ms:
            return
        m_a, m_b = self.motor.m_a, self.motor.m_b
        state = "silent" if max(m_a, m_b) < 1.0 else (f"{HALF_CENTRE[0]} tonic" if m_a > m_b else
                                                       f"{HALF_CENTRE[1]} tonic")
        # the last recovery did not take when no switch came after it: escalate
        relocked = self.lockups and now - self._recovered_ms <= g.lost_after_ms + g.relock_ms
        self._escalation = self._escalation + 1 if relocked else 0
        reset, clamp_ms = g.recovery(self._escalation, get_capabilities(self.backend).resets_state)
        if reset and self.link is not None:
            self.link.send_reset(self.steps_done)       # reaches the board with the link's delay
        elif reset:
            self.session.reset_state()
        if clamp_ms:
            self._clamp_until_ms = now + clamp_ms
        self._recovered_ms = now + clamp_ms
        action = "+".join(a for a, on in (("reset", reset), ("clamp", clamp_ms > 0)) if on)
        self.lockups.append({"t_s": self.t_s, "network_t_ms": now, "state": state, "action": action,
                             "level": self._escalation, "clamp_ms": clamp_ms, "since_switch_ms": now - last})

    def state(self) -> ControllerState:
        """The controller's outputs now: sensor, Ref rate, drives, phases and online frequency."""
        f = self.motor.frequency_hz()
        f = None if math.isnan(f) else f
        swing = self.leg_phase < 1.0 - self.duty_factor
        return ControllerState(
            t_s=self.t_s, network_t_ms=self.network_t_ms, voltage_v=float(self.voltage_v),
            fsr_voltage_v=float(self.fsr_voltage_v), ref_rate_hz=self.ref_rate_hz,
            drive={g: float(self.motor.drive(g)[0]) for g in HALF_CENTRE},
            phase_rad={g: float(self.motor.phase_rad(g)) for g in HALF_CENTRE},
            swing={g: bool(self.motor.drive(g)[0] > 0) for g in HALF_CENTRE},
            network_phase_rad=self.motor.network_phase_rad(), gait=self.gait, duty_factor=self.duty_factor,
            command_drive={"left": self.drive.left, "right": self.drive.right},
            legs={n: {"phase_rad": float(2.0 * math.pi * p), "swing": bool(sw)}
                  for n, p, sw in zip(self._leg_names, self.leg_phase, swing)},
            cpg_frequency_hz=f, lockups=len(self.lockups),
            step_frequency_hz=None if f is None else f / 2.0 / self.timing.time_scale)

    def result(self) -> SimulationResult:
        """The network's spikes so far, as a :class:`SimulationResult` (times in network ms)."""
        if not self.keep_spikes:
            raise ConfigError("this controller keeps no spikes (keep_spikes=False)")
        if self._events:
            steps = np.concatenate([e[0] for e in self._events])
            cells = np.concatenate([e[1] for e in self._events])
        else:
            steps, cells = np.zeros(0, np.int64), np.zeros(0, np.int32)
        dt = self.network.dt
        spikes = SpikeData((steps + 1) * dt, cells, dict(self.session.slices), self.steps_done * dt)
        stim = constant(self.open_loop_voltage_v or 0.0, mapping=self.mapping)
        return SimulationResult(spikes, self.network, stim, self.seed, self.backend, dt,
                                connections=self.session.connections[0],
                                closed_loop=self.open_loop_voltage_v is None)


def gait_legs(gait: str) -> tuple[Leg, ...]:
    """Abstract legs of a gait (no joints): for a controller that only reports phases (``scpg live``)."""
    return tuple(Leg(name, "", "", "") for name in gait_pattern(gait).offsets)
