"""``scpg live``: a real FSR over a serial port drives the sCPG in real time.

Input: one sample per line (``\\n`` or ``\\r\\n``): ``channels`` comma-separated
values (one FSR per foot, or one), each either ADC counts in ``[0, adc_full_scale]``
(``--format counts``; volts = counts / full scale x ``adc_ref_v``) or volts in [0, 5]
(``--format volts``). Ref is driven by the mean of the channels. A line that is not
``channels`` numbers is *garbage*; a number outside the range (or NaN/inf) is *out of
range*; a fragment without its start (the first line after (re)connecting) or without its
end (when the port drops) is *partial*. All three are counted and skipped.

Commands (``--commands stdin``): one per line on standard input, the fields of
:func:`scpg.robot.control.pattern.parse_command_fields` (``speed=0.5,turn=-0.2``, ``gait=walk``,
``stop``); a bad line is counted (``bad_commands``) and reported on stderr, never fatal.

Safe state, when no valid sample arrives (documented in docs/robots.md):

* ``ok``        - the last valid sample is at most ``timeout_s`` old; it drives Ref;
* ``hold``      - for the next ``hold_s`` the last valid voltage is held;
* ``fallback``  - after that Ref is driven at ``fallback_v`` (0 V: Ref silent, the
  half-centre keeps its intrinsic rhythm);
* ``waiting``   - no valid sample yet since start: ``fallback_v``.

In ``fallback`` and ``waiting`` the legs stand still (``safe_state = "stand"``, default: drive
0, neutral stance, feet down) or keep stepping on the network's intrinsic rhythm (``step``).

The line format, the reader, the port and the watchdog are :mod:`scpg.sensors.serial_fsr`.

With ``model`` the JSON lines carry that robot's joint targets (rad), made by the same
gait mapping as the simulation (:mod:`scpg.robot.specs`; no MuJoCo needed). The
controller keeps no spikes, so memory stays flat over hours. The wire protocol is in
docs/robots.md.

A port that fails (unplugged board) is closed and reopened every ``reconnect_s``.
Each transition is reported on stderr. Output: one JSON object per
``1 / output_rate_hz`` on stdout, or as UDP datagrams to ``--udp HOST:PORT``.
``--mcap FILE`` records the session as ROS 2 channels, and ``--foxglove PORT`` serves the same channels live
to Foxglove (the Foxglove SDK's WebSocket server on 127.0.0.1; :mod:`scpg.robot.mcap_log`), from a thread of
its own like the output: the control loop never waits on a viewer.
"""

from __future__ import annotations

import faulthandler
import os
import queue
import socket
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path

from scpg.errors import ConfigError, Terminated, check_choice, check_number
from scpg.flags import nested, option
from scpg.records import dumps
from scpg.robot.config import _robot_names, controller_config, controller_field
from scpg.robot.control.controller import SCPGController, gait_legs
from scpg.robot.control.gait import GaitParameters
from scpg.robot.control.pacing import Pacer
from scpg.robot.control.pattern import GAIT_PATTERNS, Command, Steering, parse_command_fields
from scpg.sensors.mapping import V_MAX, V_MIN
from scpg.sensors.serial_fsr import LineReader, SafeState, SampleFormat, SerialPort

#: Lines in a row with another channel count than ``--channels`` before ``scpg live`` says so.
CHANNEL_WARNING_LINES = 5
#: ``safe_state`` values: what the legs do while no valid sample drives Ref.
SAFE_STATES = ("stand", "step")

MESSAGES = {
    "ok": "sensor ok",
    "hold": "no valid sample for {timeout:g} s: holding the last valid value {v:.3f} V for {hold:g} s",
    "fallback": "no valid sample for {total:g} s: safe state, Ref driven at {fallback:g} V",
    "waiting": "waiting for the first valid sample",
}


def _ids(text: str | None) -> tuple[int, ...] | None:
    """``"1,2,3"`` -> ``(1, 2, 3)``; a bad list is one line."""
    if not text:
        return None
    try:
        return tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise ConfigError(f"ids = {text!r} is not a comma-separated list of servo ids") from None


@dataclass(frozen=True)
class LiveConfig:
    """``scpg live``'s settings (units in the names; see the module docstring). ``gait`` defaults to the
    ``model``'s (trot without a model); ``time_scale`` to the model's (1, real time, without)."""

    port: str = field(metadata=option("serial device, e.g. /dev/ttyACM0", flag="--serial", metavar="PORT",
                                      required=True))
    baud: int = field(default=115200, metadata=option("baud rate"))
    sample_format: SampleFormat = field(default=SampleFormat(), metadata=nested(SampleFormat))   # --format, ...
    gait: str | None = field(default=None, metadata=option(
        lambda: f"gait: {', '.join(GAIT_PATTERNS)} (default: the model's, or trot)"))
    seed: int = field(default=1, metadata=option("network seed"))
    time_scale: float | None = field(default=None, metadata=option(
        "wall s per network s (default: the model's, or 1: real time)"))
    period_ms: float = field(default=10.0, metadata=option("control period in ms of wall time"))
    output_rate_hz: float = field(default=50.0, metadata=option("JSON lines per s"))
    timeout_s: float = field(default=0.5, metadata=option("no valid sample for this long: hold"))
    hold_s: float = field(default=1.0, metadata=option("hold the last value this long, then fall back"))
    fallback_v: float = field(default=0.0, metadata=option("safe-state sensor voltage in V"))
    reconnect_s: float = field(default=0.5, metadata=option("wait between tries to reopen a lost port, s"))
    duration_s: float | None = field(default=None, metadata=option("stop after this many s (default: until Ctrl-C)"))
    udp: str | None = field(default=None, metadata=option("send the JSON lines as UDP datagrams instead",
                                                          metavar="HOST:PORT"))
    lock_guard: str = controller_field("lock_guard")
    model: str | None = field(default=None, metadata=option(
        lambda: "emit this robot's joint targets through the simulation's gait mapping: "
        + ", ".join(_robot_names())))
    safe_state: str = field(default="stand", metadata=option(
        lambda: f"legs while no valid sample drives Ref: {', '.join(SAFE_STATES)}"))
    speed: float = field(default=1.0, metadata=option("stride scale, 0 stand"))
    turn: float = field(default=0.0, metadata=option("-1 to 1, > 0 turns left"))
    dynamixel: str | None = field(default=None, metadata=option(
        "also drive Dynamixel servos on this serial port: each joint target as a goal position, one sync-write "
        "a control period (needs --model; the servo table in scpg.robot.hardware.servos)", metavar="PORT"))
    protocol: int | None = field(default=None, metadata=option(
        "Dynamixel protocol, 1 or 2 (default the model's servos': AX-12A 1, X-series 2)", choices=(1, 2)))
    ids: tuple[int, ...] | None = field(default=None, metadata=option(
        "comma-separated servo ids, one per joint in the robot's joint order (default 1, 2, ...)", parse=_ids))
    dynamixel_baud: int = field(default=1_000_000, metadata=option("Dynamixel bus baud rate"))
    mcap: str | None = field(default=None, metadata=option(
        "also record the session as MCAP into this file (ROS 2 schemas, session time; scpg.robot.mcap_log)",
        metavar="FILE"))
    foxglove: int | None = field(default=None, metadata=option(
        "also serve the session live to Foxglove on this WebSocket port of 127.0.0.1 (the --mcap channels; "
        "0: any free port, said on stderr; needs pip install foxglove-sdk)", metavar="PORT"))
    commands: str | None = field(default=None, metadata=option(
        "read commands from stdin, one per line: speed=0.5,turn=-0.2 | gait=walk | stop", choices=("stdin",)))
    force: bool = field(default=False, metadata=option(
        "let --mcap replace an existing file (the session is recorded into a staged file beside it, which "
        "replaces it when the session ends)"))
    preset: str = controller_field("preset")
    backend: str = controller_field("backend")
    mapping: str | None = controller_field("mapping")
    sensor_gain: float = controller_field("sensor_gain")
    sensor_offset_v: float = controller_field("sensor_offset_v")
    board_latency_ms: float = controller_field("board_latency_ms")
    board_jitter_ms: float = controller_field("board_jitter_ms")

    def controller(self, build_network: bool = True):
        """The session's :class:`~scpg.robot.control.config.ControllerConfig`: the same record, from the same
        flags, as a simulated walk's (:func:`scpg.robot.config.controller_config`), with the model's defaults
        filled (:meth:`~scpg.robot.control.config.ControllerConfig.resolved`); without a model, the gait is
        trot and the time scale 1 unless given. The FSR is read every control period; no spikes are kept."""
        from dataclasses import replace

        config = controller_config(preset=self.preset, backend=self.backend, seed=self.seed, gait=self.gait,
                                   mapping=self.mapping, lock_guard=self.lock_guard, time_scale=self.time_scale,
                                   sensor_gain=self.sensor_gain, sensor_offset_v=self.sensor_offset_v,
                                   sensor_rate_hz=1000.0 / self.period_ms, keep_spikes=False,
                                   build_network=build_network, board_latency_ms=self.board_latency_ms,
                                   board_jitter_ms=self.board_jitter_ms)
        if self.model is not None:
            from scpg.robot.specs import robot_spec

            return config.resolved(robot_spec(self.model))
        return replace(config, gait=self.gait or "trot", time_scale=self.time_scale or 1.0,
                       mapping=self.mapping or "phase")

    def __post_init__(self) -> None:
        check_number("baud", self.baud, low=50, high=10_000_000, integer=True)
        if self.dynamixel is not None and not self.dynamixel.strip():
            raise ConfigError(f"dynamixel = {self.dynamixel!r} is empty; allowed: the servo bus's serial port, e.g. "
                              "/dev/ttyUSB0")
        if self.dynamixel is not None:
            from scpg.robot.hardware.servos import servo_table

            servo_table(self.model, self.ids)          # the model has a servo table, the ids fit it
            check_number("dynamixel_baud", self.dynamixel_baud, low=9600, high=10_000_000, integer=True)
        if self.model is None and self.gait is not None:
            check_choice("gait", self.gait, list(GAIT_PATTERNS))
        check_number("period_ms", self.period_ms, low=1.0, high=1000.0)
        self.controller(build_network=False)      # every controller flag, checked as a walk's are
        check_choice("safe_state", self.safe_state, list(SAFE_STATES))
        Command(self.speed, self.turn)
        if self.commands is not None:
            check_choice("commands", self.commands, ["stdin"])
        check_number("output_rate_hz", self.output_rate_hz, low=0.1, high=1000.0)
        check_number("timeout_s", self.timeout_s, low=0.001, high=3600.0)
        check_number("hold_s", self.hold_s, low=0.0, high=3600.0)
        check_number("fallback_v", self.fallback_v, low=V_MIN, high=V_MAX)
        check_number("reconnect_s", self.reconnect_s, low=0.01, high=3600.0)
        if self.duration_s is not None:
            check_number("duration_s", self.duration_s, low=0.01, high=10**7)
        if self.udp is not None:
            _udp_address(self.udp)
        if self.mcap is not None:
            self._check_mcap()
        if self.foxglove is not None:
            check_number("foxglove", self.foxglove, low=0, high=65535, integer=True)
            try:
                import foxglove  # noqa: F401
            except ImportError as err:
                raise ConfigError(f"--foxglove needs the Foxglove SDK ({err}); install it with: "
                                  "pip install foxglove-sdk") from None

    def _check_mcap(self) -> None:
        """``--mcap``: a new file in a writable folder, or (``--force``) an existing file to replace; checked
        before the session starts, so that a refused session never touches an earlier recording."""
        from scpg.errors import check_output_file

        path = Path(self.mcap)
        if path.is_dir():
            raise ConfigError(f"mcap = {self.mcap!r} is a folder; allowed: a file")
        if path.exists() and not self.force:
            raise ConfigError(f"mcap = {self.mcap!r} exists; allowed: a new file, or --force to replace it")
        check_output_file("mcap", path)


def _finish_recording(recorder, path: str, log) -> None:
    """Close the recording (the session so far, with its footer) and let it replace ``path`` only now, whole;
    one that cannot be closed (the disk full) is dropped and an earlier file at ``path`` kept."""
    from scpg.outputs import describe

    try:
        recorder.close()
    except OSError as err:
        Path(recorder.path).unlink(missing_ok=True)
        log(f"the recording could not be closed ({describe(err)}) and is dropped; {path} is as it was")
        return
    os.replace(recorder.path, path)


def _staged_path(path: str):
    """Where a session is recorded until it ends: a hidden file beside ``path`` (the same file system)."""
    p = Path(path)
    return p.with_name(f".{p.name}.partial-{os.getpid()}")


def _udp_address(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"udp = {text!r} is not HOST:PORT; allowed: e.g. 127.0.0.1:9870")
    return host, int(port)


class LiveLoop:
    """One live controller without its clock and port: :meth:`feed` lines, :meth:`command`, :meth:`tick` (testable).

    ``tick(now)`` advances the network by one control period and, when ``record`` is set, returns
    the JSON record of that moment (see docs/robots.md, "Wire protocol").
    """

    def __init__(self, cfg: LiveConfig, log):
        self.cfg, self.log = cfg, log
        self.dt_s = cfg.period_ms / 1000.0
        controller = cfg.controller()
        if cfg.model is not None:
            from scpg.robot.specs import robot_spec

            spec = robot_spec(cfg.model)
            legs, params, self.joint_names = spec.legs, spec.gait_parameters, spec.joint_names
        else:
            legs, params, self.joint_names = gait_legs(controller.gait), GaitParameters(), ()
        self.ctrl = SCPGController(legs, controller, params, controller.timing)
        self.steering = Steering(cfg.speed, cfg.turn)
        self.ctrl.set_drives(*self.steering.drives())
        self.safe = SafeState(cfg.timeout_s, cfg.hold_s, cfg.fallback_v)
        self.counts = {"valid": 0, "garbage": 0, "out_of_range": 0, "partial": 0}
        self.bad_commands = 0
        self.foot_v: tuple[float, ...] | None = None
        self.steps = 0
        self.standing = False
        self.targets = None          # the joint targets of the last tick (rad): what a servo bus is sent
        self._warned_channels, self._other_counts, self._other_n = False, 0, None
        self._apply_safe_state(self.safe.state)

    def feed(self, now: float, lines: list[bytes]) -> None:
        """Parse sample lines that arrived by wall time ``now`` (s)."""
        for line in lines:
            kind, values = self.cfg.sample_format.parse_channels(line)
            self.counts[kind] += 1
            if values is not None:
                self.foot_v = values
                self.safe.sample(now, sum(values) / len(values))
            elif not self._warned_channels:
                self._check_channel_count(line)

    def _check_channel_count(self, line: bytes) -> None:
        """After :data:`CHANNEL_WARNING_LINES` lines in a row with one other number of values than
        ``--channels`` (and none valid), say so once: a wrong ``--channels`` looks like garbage otherwise."""
        n = len(line.split(b","))
        expected = self.cfg.sample_format.channels
        self._other_counts = self._other_counts + 1 if n != expected and n == self._other_n else int(n != expected)
        self._other_n = n
        if self._other_counts >= CHANNEL_WARNING_LINES and self.counts["valid"] == 0:
            self._warned_channels = True
            self.log(f"warning: the last {self._other_counts} lines have {n} value{'s' * (n != 1)} each and "
                     f"--channels is {expected}: every line is counted as garbage; allowed: --channels {n}")

    def command(self, text: str) -> None:
        """Apply one command line (``speed=..``, ``turn=..``, ``gait=..``, ``stop``); a bad one is counted and logged."""
        try:
            fields_ = parse_command_fields(text)
            if "heading" in fields_:
                raise ConfigError("command heading needs the robot's yaw, which scpg live does not have")
            if "gait" in fields_:
                if self.cfg.model is not None:
                    from scpg.robot.specs import robot_spec

                    check_choice(f"command gait (of the {self.cfg.model})", fields_["gait"],
                                 list(robot_spec(self.cfg.model).gait_names))
                self.ctrl.set_gait(fields_["gait"])
            self.steering.apply(fields_)
        except ConfigError as exc:
            self.bad_commands += 1
            self.log(f"command {text.strip()!r} refused: {exc}")
            return
        self._apply_safe_state(self.safe.state)

    def _apply_safe_state(self, state: str) -> None:
        self.standing = self.cfg.safe_state == "stand" and state in ("fallback", "waiting")
        self.ctrl.set_drives(*((0.0, 0.0) if self.standing else self.steering.drives()))

    def stop(self, now: float) -> dict:
        """The safe state at once (legs stand: the drives are set to 0 without the low-pass) and its record."""
        self.standing = True
        self.ctrl.set_drives(0.0, 0.0)
        self.ctrl.drive.left = self.ctrl.drive.right = 0.0
        record = self.tick(now, record=True)
        record["state"] = "stopped"
        return record

    def tick(self, now: float, record: bool = False) -> dict | None:
        """One control period at wall time ``now`` (s); the record if asked for."""
        before = self.safe.state
        state, volts = self.safe.update(now)
        if state != before:
            c = self.cfg
            self.log(MESSAGES[state].format(timeout=c.timeout_s, hold=c.hold_s, v=volts,
                                            total=c.timeout_s + c.hold_s, fallback=c.fallback_v))
            self._apply_safe_state(state)
        targets = self.ctrl.step(self.dt_s, volts)
        self.targets = targets
        self.steps += 1
        if not record:
            return None
        s = self.ctrl.state()
        groups = self.ctrl.groups
        legs = {}
        for i, leg in enumerate(self.ctrl.legs):
            entry = {"group": groups[i], **s.legs[leg.name]}
            if self.joint_names:
                entry["hip_rad"], entry["lift_rad"] = float(targets[2 * i]), float(targets[2 * i + 1])
            legs[leg.name] = entry
        out = {"t_s": round(self.steps * self.dt_s, 6), "state": state, "voltage_v": volts,
               "foot_voltages_v": list(self.foot_v) if state in ("ok", "hold") and self.foot_v else None,
               "ref_rate_hz": s.ref_rate_hz, "cpg_frequency_hz": s.cpg_frequency_hz,
               "step_frequency_hz": s.step_frequency_hz, "phase_rad": s.phase_rad, "swing": s.swing,
               "network_phase_rad": s.network_phase_rad, "gait": s.gait, "duty_factor": s.duty_factor,
               "standing": self.standing, "command_drive": s.command_drive, "legs": legs,
               "counts": dict(self.counts), "bad_commands": self.bad_commands, "lockups": s.lockups}
        if self.joint_names:
            out["model"] = self.cfg.model
            out["joints"] = {name: float(x) for name, x in zip(self.joint_names, targets)}
        return out


#: The diagnostic level of each sensor state (``diagnostic_msgs/DiagnosticStatus``: 0 OK, 1 WARN).
STATE_LEVELS = {"ok": 0, "hold": 1, "fallback": 1, "waiting": 1, "stopped": 0}


class _McapSession:
    """Streamed records into the channels of :mod:`scpg.robot.mcap_log` (session time, s): into an MCAP file, or
    to a Foxglove server; with ``body`` (:class:`~scpg.robot.mcap_log.LiveBody`) also the robot's description,
    its commanded ``/joint_states`` and ``/tf``.

    A write that fails (a full disk, the file-size limit) is said at once in one line and stops the recording;
    the session and its control loop go on."""

    def __init__(self, recorder, log=lambda m: None, body=None):
        self.rec, self.state, self.gait, self.log, self.body = recorder, None, None, log, body
        self.failed: OSError | None = None
        self.started, self.lockups = False, 0

    def write(self, record: dict) -> None:
        if self.failed is not None:
            return
        try:
            self._write(record)
        except OSError as err:
            from scpg.outputs import describe

            self.failed = err
            self.log(f"recording stopped: {describe(err)} ({self.rec.path}); the session goes on")

    def _write(self, record: dict) -> None:
        rec, t, body = self.rec, record["t_s"], self.body
        if not self.started:
            self.started = True
            rec.diagnostic(t, 0, "scpg/live", "live session", {"model": record.get("model") or "",
                                                                "gait": record["gait"]})
            if body is not None:
                rec.description(t, body.desc.urdf)
                rec.tf(t, body.static, static=True)
        if "joints" in record:
            names, values = list(record["joints"]), list(record["joints"].values())
            rec.joints("/joint_targets", t, names, values)
            if body is not None:        # no joint is sensed: the commanded positions, as the servos are sent them
                rec.joints("/joint_states", t, names, values)
                rec.tf(t, body.transforms(values))
        if record.get("foot_voltages_v"):
            volts = record["foot_voltages_v"]
            rec.array("/sensor/foot_voltages", t, [f"ch{k}" for k in range(len(volts))], volts)
        rec.scalar("/sensor/voltage", t, record["voltage_v"])
        rec.scalar("/cpg/ref_rate", t, record["ref_rate_hz"])
        rec.scalar("/cpg/phase_a", t, record["phase_rad"]["A"])
        rec.scalar("/cpg/frequency", t, record["cpg_frequency_hz"])
        drive = record["command_drive"]
        rec.array("/cpg/drive", t, ("left", "right"), (drive["left"], drive["right"]))
        if record["state"] != self.state:
            self.state = record["state"]
            rec.text("/sensor/state", t, self.state)
            rec.diagnostic(t, STATE_LEVELS.get(self.state, 1), "scpg/sensor", self.state,
                           {"voltage_v": record["voltage_v"]})
        if record.get("lockups", 0) > self.lockups:
            self.lockups = record["lockups"]
            rec.diagnostic(t, 1, "scpg/lock_guard", "rhythm lost: recovered", {"lockups": self.lockups})
        if record["gait"] != self.gait:
            self.gait = record["gait"]
            rec.text("/gait", t, self.gait)


#: Records the output may hold while its consumer lags (about 5 s at 50 records/s); more are dropped.
OUTPUT_QUEUE = 256
#: The longest the way out may take (s) once the loop ends (stand pose, outputs, ports, the MCAP's last write):
#: past it, every thread's stack goes to stderr and the process exits with status 1, the servos holding the last
#: pose sent (see :func:`run_live`'s ``shutdown_limit_s``).
SHUTDOWN_LIMIT_S = 20.0


class Output:
    """The JSON lines on their way out, from a thread of their own: the control loop never waits on a slow
    consumer (a full stdout pipe, a paused terminal, a UDP socket without room). A line that finds the
    queue full is dropped and counted (``dropped_outputs`` in every record and in the summary)."""

    def __init__(self, out=None, sock=None, addr=None, maxsize: int = OUTPUT_QUEUE):
        self.out, self.sock, self.addr = out, sock, addr
        self.queue: queue.Queue = queue.Queue(maxsize=maxsize)
        self.dropped = 0
        self.failed: BaseException | None = None
        self._thread = threading.Thread(target=self._drain, daemon=True)
        self._thread.start()

    def send(self, line: str) -> bool:
        """Queue one line; False (and counted) if the consumer is too far behind."""
        try:
            self.queue.put_nowait(line)
            return True
        except queue.Full:
            self.dropped += 1
            return False

    def _drain(self) -> None:
        while True:
            line = self.queue.get()
            if line is None:
                return
            try:
                if self.sock is not None:
                    self.sock.sendto(line.encode(), self.addr)
                else:
                    self.out.write(line + "\n")
                    self.out.flush()
            except (OSError, ValueError) as err:    # the reader went away: keep the loop, drop the rest
                self.failed = err
                self.dropped += 1

    def close(self, timeout_s: float = 2.0) -> None:
        """Let the queued lines go for at most ``timeout_s`` (a stalled consumer does not hold the exit)."""
        try:
            self.queue.put(None, timeout=timeout_s)
        except queue.Full:
            return
        self._thread.join(timeout=timeout_s)


class LiveView:
    """The session served to Foxglove (``--foxglove``): records go into a bounded queue, and a thread of its own
    turns them into the channels (:class:`_McapSession` on a :class:`~scpg.robot.mcap_log.FoxgloveServer`), so the
    control loop never waits on a viewer; a record that finds the queue full is dropped and counted."""

    def __init__(self, port: int, model: str | None, log, maxsize: int = OUTPUT_QUEUE):
        from scpg.robot.mcap_log import FoxgloveServer, live_body

        try:
            self.server = FoxgloveServer(port)
        except Exception as err:          # the SDK's own error (a port in use): one line
            raise ConfigError(f"foxglove = {port}: cannot serve there ({err}); allowed: a free port, or 0") from None
        self.session = _McapSession(self.server, log, live_body(model, log))
        self.queue: queue.Queue = queue.Queue(maxsize=maxsize)
        self.dropped, self.log, self.failed = 0, log, None
        self._thread = threading.Thread(target=self._drain, daemon=True)
        self._thread.start()

    @property
    def port(self) -> int:
        return self.server.port

    def send(self, record: dict) -> None:
        try:
            self.queue.put_nowait(record)
        except queue.Full:
            self.dropped += 1

    def _drain(self) -> None:
        while True:
            record = self.queue.get()
            if record is None:
                return
            if self.failed is not None:
                continue
            try:
                self.session.write(record)
                self.server.resend_latched()
            except Exception as err:             # said once; the session and its control loop go on
                self.failed = err
                self.log(f"foxglove: the live view stopped ({type(err).__name__}: {err}); the session goes on")

    def close(self, timeout_s: float = 2.0) -> None:
        try:
            self.queue.put(None, timeout=timeout_s)
            self._thread.join(timeout=timeout_s)
        except queue.Full:
            pass
        self.server.close()


def _stdin_commands(q: queue.Queue) -> None:
    for line in sys.stdin:
        if line.strip():
            q.put(line)


def _arm_shutdown_limit(limit_s: float | None) -> None:
    """Start (or restart) the clock of the way out: past ``limit_s`` the stacks go to stderr and the process exits."""
    if limit_s is not None:
        faulthandler.dump_traceback_later(limit_s, exit=True)


def run_live(cfg: LiveConfig, out=None, log=None, shutdown_limit_s: float | None = None) -> dict:
    """Run until ``duration_s`` (or Ctrl-C); write JSON lines to ``out`` (default stdout) or UDP; return the counts.

    ``shutdown_limit_s`` (s; the command line passes :data:`SHUTDOWN_LIMIT_S`): a way out that takes longer (a
    port that never drains, a lock left by the interrupt) dumps every thread's stack to stderr and ends the
    process with status 1, instead of hanging with the robot unattended. None: no limit (in-process use)."""
    out = out or sys.stdout
    log = log or (lambda m: print(f"scpg live: {m}", file=sys.stderr, flush=True))
    loop = LiveLoop(cfg, log)
    dt_s = loop.dt_s
    reader = LineReader()
    port = SerialPort(cfg.port, cfg.baud, cfg.reconnect_s, log)
    commands: queue.Queue = queue.Queue()
    if cfg.commands == "stdin":
        threading.Thread(target=_stdin_commands, args=(commands,), daemon=True).start()
    sock = addr = None
    if cfg.udp:
        addr = _udp_address(cfg.udp)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    recorder = session = None
    bus = view = None
    if cfg.foxglove is not None:             # before the servos: a port in use refuses the session untouched
        view = LiveView(cfg.foxglove, cfg.model, log)
        log(f"foxglove: serving ws://127.0.0.1:{view.port}")
    if cfg.dynamixel:
        from scpg.robot.hardware.servos import ServoBus, servo_table

        bus = ServoBus(cfg.dynamixel, servo_table(cfg.model, cfg.ids), cfg.dynamixel_baud,
                       None if cfg.protocol is None else float(cfg.protocol))
        try:
            bus.open()                               # torque on; every servo must answer
        except BaseException:
            if view is not None:
                view.close()
            raise
        log(f"dynamixel: {len(bus.table.joints)} {bus.table.model.name} servos on {cfg.dynamixel}")
    body = None
    if cfg.mcap:                  # the robot's frames load (MuJoCo) before the clock starts
        from scpg.robot.mcap_log import live_body

        body = live_body(cfg.model, log)
    output = Output(out, sock, addr)
    next_out = 0.0
    pacer = Pacer(dt_s)
    pacer.start()
    port.open_first()
    if cfg.mcap:                  # opened once every port has: a refused session leaves an earlier file whole
        from scpg.robot.mcap_log import McapRecorder

        recorder = McapRecorder(_staged_path(cfg.mcap))
        session = _McapSession(recorder, log, body)
    log(MESSAGES["waiting"])
    try:
        while cfg.duration_s is None or loop.steps * dt_s < cfg.duration_s:
            now = pacer.elapsed_s()
            loop.feed(now, port.read(now, reader))
            loop.counts["partial"] = reader.partial
            while not commands.empty():
                loop.command(commands.get_nowait())
            due = (loop.steps + 1) * dt_s >= next_out
            record = loop.tick(now, record=due)
            if bus is not None and loop.targets is not None:
                bus.goal(loop.targets)                 # one sync-write packet a control period
            if record is not None:
                next_out += 1.0 / cfg.output_rate_hz
                record["disconnects"], record["missed_deadlines"] = port.disconnects, pacer.missed
                record["dropped_outputs"] = output.dropped
                if session is not None:
                    session.write(record)
                if view is not None:
                    view.send(record)
                output.send(dumps(record))
            pacer.wait(loop.steps * dt_s)
    except (KeyboardInterrupt, Terminated):
        _arm_shutdown_limit(shutdown_limit_s)
        final = {**loop.stop(pacer.elapsed_s()), "disconnects": port.disconnects, "missed_deadlines": pacer.missed,
                 "dropped_outputs": output.dropped}
        if session is not None:
            session.write(final)
        if view is not None:
            view.send(final)
        output.send(dumps(final))       # the outputs go to the safe state first, then the command stops
        raise       # the command line says "interrupted" in one line
    finally:
        _arm_shutdown_limit(shutdown_limit_s)
        if bus is not None:                          # the stand pose, held, on every way out
            if not loop.standing:
                loop.stop(pacer.elapsed_s())
            bus.close(loop.targets)
        output.close()
        if view is not None:
            view.close()
        port.close()
        if recorder is not None:
            _finish_recording(recorder, cfg.mcap, log)
        if sock is not None:
            sock.close()
        if shutdown_limit_s is not None:
            faulthandler.cancel_dump_traceback_later()
    summary = {"counts": loop.counts, "disconnects": port.disconnects, "missed_deadlines": pacer.missed,
               "steps": loop.steps, "dropped_outputs": output.dropped,
               "transitions": [(round(t, 3), a, b) for t, a, b in loop.safe.transitions]}
    if view is not None:
        summary["dropped_foxglove"] = view.dropped
    log("done: " + dumps(summary))
    return summary
