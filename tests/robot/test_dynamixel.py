"""Dynamixel output end to end: dynamixel-sdk writes to a pseudo-terminal where a simulated servo bus parses
every packet, checks its checksum (protocol 1.0) or CRC (2.0), answers status packets and keeps the goal
positions; those equal the simulation's joint targets for the same sensor readings."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading

import pytest
from tests.waiting import wait_until

pytest.importorskip("dynamixel_sdk")
pytestmark = pytest.mark.serial

from scpg.robot.compose import ControllerConfig  # noqa: E402
from scpg.robot.control.controller import LoopTiming, SCPGController  # noqa: E402
from scpg.robot.hardware.live import LiveConfig, LiveLoop  # noqa: E402
from scpg.robot.hardware.servos import ServoBus, servo_table  # noqa: E402
from scpg.robot.specs import robot_spec  # noqa: E402

DT = 0.01


def crc16(data: bytes) -> int:
    """CRC-16 of Dynamixel protocol 2.0 (polynomial 0x8005, initial 0, not reflected), bit by bit."""
    crc = 0
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


class SimulatedBus:
    """Servos on the master side of a pty: every packet parsed and checked; WRITE answered, SYNC_WRITE kept."""

    def __init__(self, protocol: int, ids):
        self.protocol, self.ids = protocol, set(ids)
        self.master, self.slave = os.openpty()
        self.name = os.ttyname(self.slave)
        self.buffer = b""
        self.bad = 0
        self.writes: list[tuple[int, int, bytes]] = []    # (id, address, data) of WRITE packets
        self.goals: list[dict[int, int]] = []           # one dict id -> tick per SYNC_WRITE
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def close(self):
        self._stop.set()
        self._thread.join(timeout=5)
        self._drain()          # what arrived after the reader's last look (a loaded machine: the stand pose)
        os.close(self.master)
        os.close(self.slave)

    def _run(self):
        import select

        while not self._stop.is_set():
            ready, _, _ = select.select([self.master], [], [], 0.05)
            if ready:
                try:
                    self.buffer += os.read(self.master, 4096)
                except OSError:
                    return
                self._parse()

    def _drain(self) -> None:
        import select

        while select.select([self.master], [], [], 0)[0]:
            try:
                data = os.read(self.master, 4096)
            except OSError:
                break
            if not data:
                break
            self.buffer += data
        self._parse()

    def _reply(self, servo: int) -> None:
        if self.protocol == 1:
            body = bytes([servo, 2, 0])
            os.write(self.master, b"\xff\xff" + body + bytes([~sum(body) & 0xFF]))
        else:
            body = b"\xff\xff\xfd\x00" + bytes([servo, 4, 0, 0x55, 0])
            crc = crc16(body)
            os.write(self.master, body + bytes([crc & 0xFF, crc >> 8]))

    def _parse(self) -> None:
        while True:
            if self.protocol == 1:
                i = self.buffer.find(b"\xff\xff")
                if i < 0 or len(self.buffer) < i + 4:
                    return
                servo, length = self.buffer[i + 2], self.buffer[i + 3]
                end = i + 4 + length
                if len(self.buffer) < end:
                    return
                packet, self.buffer = self.buffer[i:end], self.buffer[end:]
                instr, params, chk = packet[4], packet[5:-1], packet[-1]
                if (~sum(packet[2:-1]) & 0xFF) != chk:
                    self.bad += 1
                    continue
            else:
                i = self.buffer.find(b"\xff\xff\xfd\x00")
                if i < 0 or len(self.buffer) < i + 7:
                    return
                servo, length = self.buffer[i + 4], self.buffer[i + 5] | self.buffer[i + 6] << 8
                end = i + 7 + length
                if len(self.buffer) < end:
                    return
                packet, self.buffer = self.buffer[i:end], self.buffer[end:]
                if crc16(packet[:-2]) != (packet[-2] | packet[-1] << 8):
                    self.bad += 1
                    continue
                instr, params = packet[7], packet[8:-2].replace(b"\xff\xff\xfd\xfd", b"\xff\xff\xfd")
            if instr == 0x03:                                   # WRITE: address, data; answered
                address = params[0] if self.protocol == 1 else params[0] | params[1] << 8
                data = params[1:] if self.protocol == 1 else params[2:]
                self.writes.append((servo, address, bytes(data)))
                if servo in self.ids:
                    self._reply(servo)
            elif instr == 0x83:                                 # SYNC_WRITE to the broadcast id: no answer
                if self.protocol == 1:
                    n, body = params[1], params[2:]
                else:
                    n, body = params[2] | params[3] << 8, params[4:]
                goals = {}
                for k in range(0, len(body), n + 1):
                    goals[body[k]] = int.from_bytes(body[k + 1:k + 1 + n], "little")
                self.goals.append(goals)


def simulation_ticks(model: str, volts: float, steps: int, table):
    """The goal positions the simulation's controller gives for the same readings, tick by tick."""
    spec = robot_spec(model)
    sim = SCPGController(spec.legs, ControllerConfig(gait=spec.gait, seed=1), spec.gait_parameters,
                         LoopTiming(spec.time_scale, 1.0 / DT))
    return [table.ticks(sim.step(DT, volts)) for _ in range(steps)]


@contextlib.contextmanager
def live_loop_on_a_bus(model: str, protocol: int):
    """``(table, bus, servos, loop)``: robot ``model``'s servo table, a simulated bus where every servo answers,
    the ``ServoBus`` on it opened (torque on) and a ``LiveLoop``; the bus is closed on the way out."""
    table = servo_table(model)
    bus = SimulatedBus(protocol, [j.servo_id for j in table.joints])
    try:
        servos = ServoBus(bus.name, table, baud=1_000_000)
        servos.open()
        yield table, bus, servos, LiveLoop(LiveConfig(port="x", model=model, timeout_s=1.0), lambda m: None)
    finally:
        bus.close()


@pytest.mark.parametrize("model, protocol", [("hexapod", 1), ("quadruped", 2), ("phantomx", 1)])
def test_the_goal_positions_are_the_simulations_joint_targets(model, protocol):
    with live_loop_on_a_bus(model, protocol) as (table, bus, servos, loop):
        for k in range(150):
            loop.feed(k * DT, [b"600"])
            loop.tick(k * DT)
            servos.goal(loop.targets)
        servos.close(loop.stop(1.5) and loop.targets)
        wait_until(lambda: len(bus.goals) >= 151, 60, "the bus receiving every packet")
    assert bus.bad == 0
    torque = [(s, a, d) for s, a, d in bus.writes if a == table.model.torque_address]
    enabled = [s for s, _, d in torque if d == b"\x01"]
    # Torque on, each servo in table order; a reply late on a loaded machine is tried again, at most ATTEMPTS times.
    assert [s for k, s in enumerate(enabled) if k == 0 or enabled[k - 1] != s] == [j.servo_id for j in table.joints]
    assert max(enabled.count(s) for s in set(enabled)) <= ServoBus.ATTEMPTS
    assert len(bus.goals) == 151 and servos.packets_sent == 151               # one packet a period, and the stand
    ids = [j.servo_id for j in table.joints]
    expected = simulation_ticks(model, 600 / 1023 * 5.0, 150, table)
    got = [[g[i] for i in ids] for g in bus.goals[:150]]
    assert got == expected
    lo, hi = table.model.min_tick, table.model.max_tick
    assert all(lo <= t <= hi for g in bus.goals for t in g.values())
    assert len(set(map(tuple, got))) > 20                                      # the legs move


def test_a_missing_servo_is_named(tmp_path):
    from scpg.errors import ConfigError

    table = servo_table("hexapod")
    bus = SimulatedBus(1, [j.servo_id for j in table.joints][:-1])              # the last id never answers
    try:
        servos = ServoBus(bus.name, table)
        with pytest.raises(ConfigError, match=f"servo id {table.joints[-1].servo_id} .* did not answer"):
            servos.open()
    finally:
        servos.port.closePort()
        bus.close()


def test_scpg_live_drives_the_bus_and_holds_the_stand_pose_on_ctrl_c():
    table = servo_table("hexapod")
    bus = SimulatedBus(1, [j.servo_id for j in table.joints])
    fsr_master, fsr_slave = os.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "scpg", "live", "--serial", os.ttyname(fsr_slave), "--model",
                             "hexapod", "--dynamixel", bus.name, "--safe-state", "stand"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        # One sensor line for each packet the bus receives: the feed follows the loop, not a clock.
        while len(bus.goals) < 100 and proc.poll() is None:
            seen = len(bus.goals)
            os.write(fsr_master, b"700\n")
            wait_until(lambda: len(bus.goals) > seen or proc.poll() is not None, 120, "a goal packet")
        assert proc.poll() is None and len(bus.goals) >= 100
        moving = len({tuple(g.values()) for g in bus.goals[-50:]}) > 5
        before = [list(g.values()) for g in bus.goals]          # what was sent before the signal
        proc.send_signal(signal.SIGINT)
        err = proc.communicate(timeout=60)[1].decode()
    finally:
        proc.kill()
        os.close(fsr_master)
        os.close(fsr_slave)
        bus.close()
    assert proc.returncode == 130 and err.strip().splitlines()[-1].startswith("scpg: interrupted"), err
    assert moving and bus.bad == 0
    standing = LiveLoop(LiveConfig(port="x", model="hexapod"), lambda m: None)
    standing.stop(0.0)                                                         # drives 0 at once: the stand pose
    stand = table.ticks(standing.targets)
    assert list(bus.goals[-1].values()) == stand                               # the last packet: the stand pose
    # ... which walking was not (what must hold, whatever number of packets a loaded machine sends in between)
    assert any(g != stand for g in before[-50:])
    assert not [w for w in bus.writes if w[1] == table.model.torque_address and w[2] == b"\x00"]   # held


@pytest.mark.parametrize("protocol", [1, 2])
def test_the_stand_pose_goes_out_after_a_packet_cut_short_by_ctrl_c(protocol):
    """Ctrl-C inside the SDK's packet leaves its port marked busy (``is_using``), and the SDK then refuses every
    later packet without a word: the stand pose was lost now and then on a loaded machine. close() frees the
    port and sends it."""
    with live_loop_on_a_bus("hexapod" if protocol == 1 else "quadruped", protocol) as (table, bus, servos, loop):
        loop.feed(0.0, [b"600"])
        loop.tick(0.0)
        assert servos.goal(loop.targets)
        servos.port.is_using = True               # what an interrupted packet leaves behind
        assert not servos.goal(loop.targets)      # the SDK refuses: COMM_PORT_BUSY (and it is counted as unsent)
        loop.stop(0.1)
        stand = table.ticks(loop.targets)
        servos.close(loop.targets)
        wait_until(lambda: len(bus.goals) >= 2, 60, "the stand pose on the bus")
    assert bus.bad == 0 and len(bus.goals) == 2 and servos.packets_sent == 2
    assert [bus.goals[-1][j.servo_id] for j in table.joints] == stand
