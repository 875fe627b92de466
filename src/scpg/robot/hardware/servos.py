"""Dynamixel servos from ``scpg live``: each joint target (rad) as a goal position, one sync-write a period.

A per-robot table (:data:`SERVO_TABLES`) gives each joint its servo id, direction, zero and limits,
and the servo model its ticks per radian, centre tick, tick range and control-table addresses:

* the hexapod and the PhantomX-class hexapod drive **AX-12A** servos (protocol 1.0): goal position 0-1023 over 300°
  (3.41 ticks per degree, centre 512), goal position at address 30 (2 bytes), torque enable at 24;
* the quadruped and the biped drive **X-series** servos (e.g. XL430-W250; protocol 2.0): 4096 ticks a
  turn, centre 2048, goal position at address 116 (4 bytes), torque enable at 64.

Torque is enabled on start (each servo must answer, or the start is refused naming its id), the
goal positions follow the controller's joint targets, and on the safe state and on exit (normal end,
Ctrl-C, SIGTERM) the stand pose is sent and held: torque stays on, so that a standing robot does not
fall. ``dynamixel-sdk`` is the ``robot`` extra.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scpg.errors import ConfigError


@dataclass(frozen=True)
class ServoModel:
    """A servo's control table: ticks per radian, centre and range of the goal, addresses (bytes)."""

    name: str
    protocol: float
    ticks_per_rad: float
    centre_tick: int
    min_tick: int
    max_tick: int
    goal_address: int
    goal_bytes: int
    torque_address: int


AX_12A = ServoModel("AX-12A", 1.0, 1023 / math.radians(300.0), 512, 0, 1023, 30, 2, 24)
X_SERIES = ServoModel("X-series (XL430-W250)", 2.0, 4096 / (2 * math.pi), 2048, 0, 4095, 116, 4, 64)


@dataclass(frozen=True)
class JointServo:
    """One joint's servo: its id, direction (+1 or -1: servo ticks per joint radian's sign) and zero (rad)."""

    joint: str
    servo_id: int
    direction: int = 1
    zero_rad: float = 0.0


@dataclass(frozen=True)
class ServoTable:
    model: ServoModel
    joints: tuple[JointServo, ...]

    def ticks(self, targets_rad) -> list[int]:
        """Goal positions (ticks, clipped to the servo's range) of joint targets in the table's joint order."""
        m = self.model
        out = []
        for j, q in zip(self.joints, targets_rad):
            tick = int(round(m.centre_tick + j.direction * (float(q) - j.zero_rad) * m.ticks_per_rad))
            out.append(min(max(tick, m.min_tick), m.max_tick))
        return out

    def angles(self, ticks) -> list[float]:
        """The joint angles (rad) that goal positions ``ticks`` stand for (the inverse of :meth:`ticks`)."""
        m = self.model
        return [j.zero_rad + (t - m.centre_tick) / (j.direction * m.ticks_per_rad) for j, t in zip(self.joints, ticks)]


def _table(model: ServoModel, robot: str) -> ServoTable:
    from scpg.robot.specs import robot_spec

    names = robot_spec(robot).joint_names
    # Ids in the spec's joint order from 1 (hip, lift of each leg); right-side legs mirror the left ones.
    return ServoTable(model, tuple(JointServo(n, k + 1, -1 if "_R" in n else 1) for k, n in enumerate(names)))


#: The servo table of each robot that ``scpg live --dynamixel`` drives.
SERVO_TABLES = {"hexapod": lambda: _table(AX_12A, "hexapod"), "quadruped": lambda: _table(X_SERIES, "quadruped"),
                "biped": lambda: _table(X_SERIES, "biped"), "phantomx": lambda: _table(AX_12A, "phantomx")}


def servo_table_of(spec) -> ServoTable:
    """The servo table of a robot whose joints are position servos (``spec.servo``): its own where
    :data:`SERVO_TABLES` has one, else ids from 1 and the right legs mirrored on the servo's tick grid (centre
    tick 512 of 0-1023, as the AX series)."""
    if spec.name in SERVO_TABLES:
        return SERVO_TABLES[spec.name]()
    model = ServoModel(f"{spec.name} servo", 1.0, 1.0 / spec.servo.tick_rad, 512, 0, 1023, 30, 2, 24)
    return ServoTable(model, tuple(JointServo(n, k + 1, -1 if "_R" in n else 1) for k, n in enumerate(spec.joint_names)))


def servo_table(model: str | None, ids: tuple[int, ...] | None = None) -> ServoTable:
    """The table for robot ``model``, with ``ids`` (one per joint, in the spec's joint order) if given."""
    if model not in SERVO_TABLES:
        raise ConfigError(f"--dynamixel needs --model, one of {', '.join(SERVO_TABLES)}; got {model!r}")
    table = SERVO_TABLES[model]()
    if ids is not None:
        if len(ids) != len(table.joints) or len(set(ids)) != len(ids) or not all(0 <= i <= 252 for i in ids):
            raise ConfigError(f"ids = {list(ids)} is not allowed; allowed: {len(table.joints)} distinct ids in "
                              "[0, 252], one per joint in the robot's joint order")
        table = ServoTable(table.model, tuple(JointServo(j.joint, i, j.direction, j.zero_rad)
                                              for j, i in zip(table.joints, ids)))
    return table


class ServoBus:
    """The Dynamixel bus on serial ``port``: torque on, goal positions by sync-write, the stand pose at the end."""

    def __init__(self, port: str, table: ServoTable, baud: int = 1_000_000, protocol: float | None = None):
        try:
            import dynamixel_sdk as dxl
        except ImportError as err:
            raise ConfigError(f"--dynamixel needs dynamixel-sdk ({err}); install it with: "
                              "pip install 'scpg[robot]'") from None
        self.dxl, self.table = dxl, table
        m = table.model
        self.port = dxl.PortHandler(port)
        self.packets = dxl.PacketHandler(protocol or m.protocol)
        self.sync = dxl.GroupSyncWrite(self.port, self.packets, m.goal_address, m.goal_bytes)
        self.baud = baud
        self.packets_sent = 0

    def open(self) -> None:
        """Open the port and enable every servo's torque (each must answer)."""
        try:
            opened = self.port.openPort() and self.port.setBaudRate(self.baud)
        except Exception as err:     # pyserial's SerialException (not an OSError) on a file that is no serial port
            raise ConfigError(f"dynamixel port = {self.port.port_name!r} cannot be opened ({type(err).__name__}: "
                              f"{err}); allowed: a serial device of a servo bus, e.g. /dev/ttyUSB0") from None
        if not opened:
            raise ConfigError(f"dynamixel port = {self.port.port_name!r} cannot be opened at {self.baud} baud")
        self.torque(True)

    #: Tries of a packet that must be answered (a bus drops one now and then; a missing servo never answers).
    ATTEMPTS = 3

    def torque(self, on: bool) -> None:
        for j in self.table.joints:
            for _ in range(self.ATTEMPTS):
                result, error = self.packets.write1ByteTxRx(self.port, j.servo_id, self.table.model.torque_address,
                                                            1 if on else 0)
                if result == self.dxl.COMM_SUCCESS and not error:
                    break
            if result != self.dxl.COMM_SUCCESS or error:
                raise ConfigError(f"dynamixel servo id {j.servo_id} ({j.joint}) did not answer the torque "
                                  f"{'enable' if on else 'disable'} ({self.packets.getTxRxResult(result)}); "
                                  "allowed: a bus with every id of the table (--ids)")

    def goal(self, targets_rad) -> bool:
        """One sync-write packet: every joint's goal position; whether the SDK sent it."""
        n = self.table.model.goal_bytes
        self.sync.clearParam()
        for j, tick in zip(self.table.joints, self.table.ticks(targets_rad)):
            self.sync.addParam(j.servo_id, list(int(tick).to_bytes(n, "little")))
        sent = self.sync.txPacket() == self.dxl.COMM_SUCCESS
        self.packets_sent += sent
        return sent

    def close(self, stand_rad=None) -> None:
        """Send the stand pose (held: torque stays on) and close the port.

        A Ctrl-C can land inside the SDK's packet, after it marked the port busy and before it freed it: the
        SDK would then refuse every later packet (``COMM_PORT_BUSY``), the stand pose among them. That packet is
        abandoned here (the port is freed) and the stand pose tried up to :data:`ATTEMPTS` times."""
        try:
            if stand_rad is not None:
                for _ in range(self.ATTEMPTS):
                    self.port.is_using = False
                    if self.goal(stand_rad):
                        break
        finally:
            self.port.closePort()
