"""``scpg live`` end to end over a pseudo-terminal pair standing in for the microcontroller:
garbage, partial and out-of-range lines are counted and skipped, the safe state holds then falls
back to 0 V when samples stop, and a disconnect is survived. Plus the parsing and watchdog units."""

import json
import os
import socket
import subprocess
import sys
import threading

import pytest
from tests.waiting import wait_until

from scpg.cli import main
from scpg.sensors.serial_fsr import LineReader, SafeState, SampleFormat

pytestmark = pytest.mark.serial


class Live:
    """``scpg live`` in a subprocess whose stdout and stderr are drained continuously (a full pipe would stall it)."""

    def __init__(self, port, *extra):
        cmd = [sys.executable, "-m", "scpg", "live", "--serial", port, "--baud", "115200", *extra]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        self.out, self.err = bytearray(), bytearray()
        self._threads = [threading.Thread(target=self._drain, args=(f, buf), daemon=True)
                         for f, buf in ((self.proc.stdout, self.out), (self.proc.stderr, self.err))]
        for t in self._threads:
            t.start()
        # the port is open (and its input flushed): start sending
        wait_until(lambda: b"opened" in self.err or self.proc.poll() is not None, 120, "the port opening")
        assert self.proc.poll() is None, self.err.decode()

    def records(self) -> list[dict]:
        """The JSON records streamed so far (whole lines only)."""
        return [json.loads(line) for line in bytes(self.out).split(b"\n")[:-1] if line.strip()]

    def wait_for(self, condition, what: str) -> None:
        """Until a streamed record satisfies ``condition`` (an event of the live loop, not a time)."""
        wait_until(lambda: any(condition(r) for r in self.records()) or self.proc.poll() is not None, 120, what)
        assert self.proc.poll() is None, self.err.decode()

    @staticmethod
    def _drain(f, buf):
        for chunk in iter(lambda: f.read1(4096), b""):
            buf.extend(chunk)

    def wait(self):
        self.proc.wait(timeout=60)
        for t in self._threads:
            t.join(timeout=10)
        return self.proc.returncode, bytes(self.out), bytes(self.err)


def _in_order(wanted: list[str], seen: list[str]) -> bool:
    """``wanted`` is a subsequence of ``seen``."""
    it = iter(seen)
    return all(any(s == w for s in it) for w in wanted)


def _send(fd, lines):
    os.write(fd, b"".join(lines))


@pytest.mark.slow
def test_live_over_a_pty_with_garbage_timeout_and_disconnect():
    master, slave = os.openpty()
    # Each step waits for what the live loop streams (its records), never for a time.
    live = Live(os.ttyname(slave), "--duration-s", "10", "--timeout-s", "1.0", "--hold-s", "1.0",
                       "--output-rate-hz", "50")
    live.wait_for(lambda r: r["state"] == "waiting", "the loop streaming before its first sample")
    _send(master, [b"x12\n"])                                     # first fragment after connect: partial
    _send(master, [b"800\n"] * 10)
    _send(master, [b"hello\n", b"\xff\xfe\n", b"1.5.2\n",          # garbage
                   b"2000\n", b"-3\n", b"nan\n"])                 # out of range (full scale 1023)
    _send(master, [b"800\n"] * 10)
    live.wait_for(lambda r: r["counts"]["valid"] == 20, "the first 20 samples read")
    live.wait_for(lambda r: r["state"] == "fallback", "silence: hold, then fallback")
    _send(master, [b"900\n"] * 10)                                 # sensor back
    live.wait_for(lambda r: r["counts"]["valid"] == 30, "the next 10 samples read")
    os.write(master, b"51")                                        # unterminated, then the board goes away
    seen = len(live.records())
    live.wait_for(lambda r: len(live.records()) > seen + 3, "the loop reading the port again")
    os.close(master)
    rc, out, err = live.wait()
    os.close(slave)
    assert rc == 0, err.decode()
    records = [json.loads(line) for line in out.decode().splitlines()]
    last = records[-1]
    assert last["counts"] == {"valid": 30, "garbage": 3, "out_of_range": 3, "partial": 2}
    assert last["disconnects"] >= 1
    states = [r["state"] for r in records]
    runs = [s for i, s in enumerate(states) if i == 0 or s != states[i - 1]]
    # In this order; a stall of a loaded machine between two lines may add a short ok -> hold -> ok of its
    # own, which the sequence allows (the counts above do not depend on time at all).
    assert _in_order(["waiting", "ok", "hold", "fallback", "ok", "hold", "fallback"], runs), runs
    assert runs[0] == "waiting" and runs[-1] == "fallback" and "fallback" not in runs[:runs.index("hold")]
    v800, v900 = 800 / 1023 * 5.0, 900 / 1023 * 5.0
    assert {round(r["voltage_v"], 6) for r in records if r["state"] == "hold"} == {round(v800, 6), round(v900, 6)}
    assert {r["voltage_v"] for r in records if r["state"] in ("fallback", "waiting")} == {0.0}
    assert all(abs(r["ref_rate_hz"] - 171.0 * r["voltage_v"] / 5.0) < 1e-9 for r in records)
    assert {"LF", "RF", "LH", "RH"} == set(last["legs"]) and last["legs"]["LF"]["group"] == "A"
    assert last["cpg_frequency_hz"] is not None and 5.0 < last["cpg_frequency_hz"] < 20.0
    text = err.decode()
    assert "no valid sample for 1 s: holding the last valid value 3.910 V for 1 s" in text and "safe state, Ref driven at 0 V" in text
    assert "serial port lost" in text


def test_live_streams_json_over_udp():
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(30)
    master, slave = os.openpty()
    live = Live(os.ttyname(slave), "--format", "volts", "--duration-s", "1.0", "--output-rate-hz", "20",
                     "--udp", f"127.0.0.1:{rx.getsockname()[1]}")
    _send(master, [b"2.5\r\n"] * 20)
    rc, out, err = live.wait()
    got = [json.loads(rx.recv(65536)) for _ in range(20)]
    os.close(master)
    os.close(slave)
    assert rc == 0, err.decode()
    assert out == b""                                  # the records went to UDP, not stdout
    assert [r["t_s"] for r in got] == sorted(r["t_s"] for r in got)
    assert any(r["state"] == "ok" and r["voltage_v"] == 2.5 for r in got)


def test_missing_port_is_a_clear_error(capsys):
    assert main(["live", "--serial", "/dev/scpg-no-such-port", "--duration-s", "0.1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "serial port = '/dev/scpg-no-such-port' cannot be opened" in err[0]


@pytest.mark.parametrize("kind, line, expected", [
    ("counts", b"0", ("valid", 0.0)), ("counts", b"1023", ("valid", 5.0)), ("counts", b" 512 ", ("valid", 512 / 1023 * 5)),
    ("counts", b"1024", ("out_of_range", None)), ("counts", b"-1", ("out_of_range", None)),
    ("counts", b"inf", ("out_of_range", None)), ("counts", b"12ab", ("garbage", None)), ("counts", b"", ("garbage", None)),
    ("volts", b"4.99", ("valid", 4.99)), ("volts", b"5.01", ("out_of_range", None)),
])
def test_sample_parsing(kind, line, expected):
    got = SampleFormat(kind).parse(line)
    assert got[0] == expected[0] and (got[1] == pytest.approx(expected[1]) if expected[1] is not None else got[1] is None)


def test_line_reader_keeps_tails_and_counts_partials():
    r = LineReader()
    assert r.feed(b"3\n4") == [b"3"]      # '3' parses as a number: kept even though it is the first line
    assert r.feed(b"5\n") == [b"45"]
    r.disconnected()
    assert r.feed(b"ab\n6\n") == [b"6"] and r.partial == 1   # first fragment after a reconnect
    r.feed(b"7" * 100)                                        # a line that never ends
    assert r.partial == 2


def test_safe_state_holds_then_falls_back():
    s = SafeState(timeout_s=0.5, hold_s=1.0, fallback_v=0.0)
    assert s.update(0.0) == ("waiting", 0.0)
    s.sample(0.1, 3.0)
    assert s.update(0.5) == ("ok", 3.0)
    assert s.update(0.7) == ("hold", 3.0)
    assert s.update(1.7) == ("fallback", 0.0)
    s.sample(2.0, 1.0)
    assert s.update(2.0) == ("ok", 1.0)
    assert [b for _, _, b in s.transitions] == ["ok", "hold", "fallback", "ok"]


@pytest.mark.parametrize("field, value, needle", [
    ("udp", "nohost", "udp = 'nohost' is not HOST:PORT"),
    ("baud", 12, "baud = 12"),
    ("timeout_s", 0.0, "timeout_s = 0.0"),
    ("fallback_v", 6.0, "fallback_v = 6.0"),
    ("gait", "gallop", "gait = 'gallop' is not allowed"),
    ("dynamixel", "", "dynamixel = '' is empty"),
])
def test_live_config_errors_name_field_and_value(field, value, needle):
    from scpg.errors import ConfigError
    from scpg.robot.hardware.live import LiveConfig

    with pytest.raises(ConfigError, match=needle.replace("(", r"\(")):
        LiveConfig(port="/dev/null", **{field: value})


@pytest.mark.slow
def test_a_consumer_that_reads_nothing_never_stalls_the_loop():
    """Nobody reads stdout (a full pipe, a paused terminal): the loop still runs its 6 s, and the lines it
    could not hand over are dropped and counted, not waited for. Before, the first full pipe stopped it."""
    master, slave = os.openpty()
    cmd = [sys.executable, "-m", "scpg", "live", "--serial", os.ttyname(slave), "--duration-s", "6",
           "--output-rate-hz", "100", "--model", "hexapod"]       # 600 records: more than the pipe and queue hold
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)   # stdout is never read
    err = bytearray()

    def read_stderr():
        for line in proc.stderr:
            err.extend(line)

    drain = threading.Thread(target=read_stderr, daemon=True)
    drain.start()
    try:
        wait_until(lambda: b"opened" in err or proc.poll() is not None, 120, "the port opening")
        _send(master, [b"700\n"] * 20)
        drain.join(timeout=120)            # stderr closes when the process ends: it must end with stdout full
        assert not drain.is_alive(), "the live loop stalled on its full stdout"
    finally:
        proc.kill()
        proc.wait()
        os.close(master)
        os.close(slave)
    done = [json.loads(line.split("done: ", 1)[1]) for line in err.decode().splitlines() if "done: " in line]
    assert done and done[0]["steps"] == 600 and done[0]["dropped_outputs"] > 0, err.decode()
    assert done[0]["counts"]["valid"] == 20


def test_the_output_queue_drops_what_a_stalled_consumer_cannot_take():
    from scpg.robot.hardware.live import Output

    class Stalled:
        def __init__(self):
            self.gate = threading.Event()
            self.lines = []

        def write(self, text):
            self.gate.wait()
            self.lines.append(text)

        def flush(self):
            pass

    out = Stalled()
    output = Output(out, maxsize=4)
    sent = [output.send(f"line {k}") for k in range(20)]     # never blocks, whatever the consumer does
    assert sent.count(False) == output.dropped >= 15
    out.gate.set()
    output.close()
    assert out.lines[0] == "line 0\n" and len(out.lines) == 20 - output.dropped


def test_live_mcap_never_touches_an_earlier_file_when_refused(tmp_path, capsys):
    """``--mcap`` onto an existing file: refused without ``--force``; with it, a session refused for its port
    leaves the earlier recording whole, and no staged file behind."""
    earlier = tmp_path / "session.mcap"
    earlier.write_bytes(b"an earlier session's recording")
    assert main(["live", "--serial", "/dev/scpg-no-such-port", "--duration-s", "0.1", "--mcap", str(earlier)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exists; allowed: a new file, or --force" in err[0], err
    assert main(["live", "--serial", "/dev/scpg-no-such-port", "--duration-s", "0.1", "--mcap", str(earlier),
                 "--force"]) == 2
    assert "serial port" in capsys.readouterr().err
    assert earlier.read_bytes() == b"an earlier session's recording"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["session.mcap"]
    summary = tmp_path / "summary.json"
    summary.write_text("{}")
    assert main(["live", "--serial", "/dev/scpg-no-such-port", "--mcap", str(summary)]) == 2   # another result
    assert summary.read_text() == "{}"


def test_live_mcap_with_force_replaces_the_file_when_the_session_ends(tmp_path):
    pytest.importorskip("mcap_ros2")
    from mcap.reader import make_reader

    master, slave = os.openpty()
    earlier = tmp_path / "session.mcap"
    earlier.write_bytes(b"old")
    live = Live(os.ttyname(slave), "--format", "volts", "--duration-s", "1.0", "--mcap", str(earlier), "--force")
    os.write(master, b"2.5\n" * 20)
    rc, _, err = live.wait()
    os.close(master)
    os.close(slave)
    assert rc == 0, err.decode()
    with open(earlier, "rb") as fh:                  # a whole MCAP (its footer read), the session's channels
        topics = {c.topic for c in make_reader(fh).get_summary().channels.values()}
    assert "/sensor/voltage" in topics
    assert sorted(p.name for p in tmp_path.iterdir()) == ["session.mcap"]


def test_live_takes_the_board_link_as_a_walk_does():
    """``scpg live --board-latency-ms/--board-jitter-ms`` reach the controller's clocks as ``scpg robot``'s do."""
    from scpg.robot.config import WalkConfig
    from scpg.robot.hardware.live import LiveConfig

    live = LiveConfig(port="/dev/null", model="hexapod", board_latency_ms=20.0, board_jitter_ms=5.0).controller(
        build_network=False)
    walk = WalkConfig(model="hexapod", board_latency_ms=20.0, board_jitter_ms=5.0).plan(build_network=False)
    assert (live.timing.board_latency_ms, live.timing.board_jitter_ms) == (20.0, 5.0)
    assert live.timing.board_link and walk.controller.timing.board_latency_ms == live.timing.board_latency_ms
    assert not LiveConfig(port="/dev/null").controller(build_network=False).timing.board_link


HANGING_WAY_OUT = """
import os, sys, threading
from scpg.robot.hardware import live
from scpg.sensors.serial_fsr import SerialPort

def hang(self):
    print("closing the port", file=sys.stderr, flush=True)
    threading.Event().wait()              # a port that never closes

SerialPort.close = hang
master, slave = os.openpty()
live.run_live(live.LiveConfig(port=os.ttyname(slave), model="hexapod", duration_s=0.05), out=open(os.devnull, "w"),
              shutdown_limit_s=float(sys.argv[1]))
"""


def test_a_way_out_that_hangs_ends_the_process_with_every_stack_on_stderr():
    """Ctrl-C or the end of a session must not leave ``scpg live`` hanging with the robot unattended: past the
    shutdown limit the process dumps its threads' stacks (where it hung) and exits with status 1."""
    proc = subprocess.run([sys.executable, "-c", HANGING_WAY_OUT, "1.0"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stderr
    assert "closing the port" in proc.stderr
    assert "Timeout (0:00:01)!" in proc.stderr and "in hang" in proc.stderr and "run_live" in proc.stderr


def test_the_command_line_arms_the_shutdown_limit(monkeypatch):
    from scpg.robot.hardware import live

    seen = {}
    monkeypatch.setattr(live, "run_live", lambda cfg, **kw: seen.update(kw))
    assert main(["live", "--serial", "/dev/null", "--model", "hexapod"]) == 0
    assert seen == {"shutdown_limit_s": live.SHUTDOWN_LIMIT_S} and 0 < live.SHUTDOWN_LIMIT_S < 60
