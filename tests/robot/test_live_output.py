"""``scpg live`` as hardware output: the simulation's joint targets, a smooth phase, one FSR per foot,
commands, a safe state that stands still, and flat memory over a long run (``LiveLoop``, no clock)."""

import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest

from scpg.robot.compose import ControllerConfig
from scpg.robot.control.controller import LoopTiming, SCPGController
from scpg.robot.hardware.live import LiveConfig, LiveLoop, SampleFormat
from scpg.robot.specs import robot_spec

DT = 0.01


def run_loop(cfg, seconds, volts_line=b"600", record_every=1, start_s=0.0):
    logs = []
    loop = LiveLoop(cfg, logs.append)
    records = []
    for k in range(int(round(seconds / DT))):
        now = start_s + k * DT
        if volts_line is not None:
            loop.feed(now, [volts_line])
        r = loop.tick(now, record=k % record_every == 0)
        if r is not None:
            records.append(r)
    return loop, records, logs


def test_joint_targets_are_the_simulations_gait_mapping():
    spec = robot_spec("quadruped")
    cfg = LiveConfig(port="x", model="quadruped", timeout_s=1.0)
    loop, records, _ = run_loop(cfg, 3.0)
    # The simulation's controller, fed the same voltage at the same times.
    sim = SCPGController(spec.legs, ControllerConfig(gait=spec.gait, seed=1), spec.gait_parameters,
                         LoopTiming(spec.time_scale, 1.0 / DT))
    volts = 600 / 1023 * 5.0
    for r in records:
        targets = sim.step(DT, volts)
        assert [r["joints"][j] for j in spec.joint_names] == pytest.approx(list(targets), abs=1e-12)
    assert set(records[-1]["joints"]) == set(spec.joint_names)
    assert np.ptp([r["joints"]["hip_LF"] for r in records[-100:]]) > 0.2     # the legs step (0.51 rad)


def test_the_phase_is_smooth_and_the_legs_take_their_gait_offsets():
    # the wave's six legs, no robot model (the simulated hexapod does not offer the wave: its AX-12As are too slow)
    loop, records, _ = run_loop(LiveConfig(port="x", gait="wave", timeout_s=1.0), 4.0)
    phase = np.unwrap([r["network_phase_rad"] for r in records[100:]])
    step = np.diff(phase)
    # Never backwards and no jump: at ~10 bursts/s the phase gains ~0.3 rad per 10 ms; the old
    # atan2 phase jumped ~1.6 rad twice per cycle.
    assert step.min() >= 0.0 and step.max() < 0.6
    network_s = 3.0 / loop.ctrl.timing.time_scale                # 3 s of robot time
    assert (phase[-1] - phase[0]) / (2 * math.pi) / network_s == pytest.approx(records[-1]["cpg_frequency_hz"] / 2,
                                                                               rel=0.2)
    # Leg phases lag the network phase by the wave's offsets (sixths of a cycle).
    last = records[-1]
    for leg, offset in {"L3": 0.0, "L2": 1 / 6, "R1": 5 / 6}.items():
        lag = (last["network_phase_rad"] - last["legs"][leg]["phase_rad"]) / (2 * math.pi)
        assert (lag - offset + 0.5) % 1.0 - 0.5 == pytest.approx(0.0, abs=1e-9)


def test_one_fsr_per_foot_drives_ref_with_their_mean():
    fmt = SampleFormat("volts", channels=4)
    assert fmt.parse_channels(b"1.0,2.0,3.0,4.0") == ("valid", (1.0, 2.0, 3.0, 4.0))
    assert fmt.parse(b"1.0,2.0,3.0,4.0") == ("valid", 2.5)
    assert fmt.parse_channels(b"1.0,2.0,3.0") == ("garbage", None)
    assert fmt.parse_channels(b"1.0,2.0,9.0,4.0") == ("out_of_range", None)
    loop, records, _ = run_loop(LiveConfig(port="x", model="quadruped", sample_format=fmt), 0.5,
                                volts_line=b"1,2,3,4")
    assert records[-1]["foot_voltages_v"] == [1.0, 2.0, 3.0, 4.0]
    assert records[-1]["voltage_v"] == 2.5 and records[-1]["ref_rate_hz"] == pytest.approx(171.0 * 2.5 / 5.0)


def test_the_safe_state_stands_still_and_step_keeps_stepping():
    spec = robot_spec("hexapod")
    neutral = [x for leg in spec.legs for x in (leg.hip_zero, leg.lift_zero)]
    for safe, still in (("stand", True), ("step", False)):
        cfg = LiveConfig(port="x", model="hexapod", safe_state=safe, timeout_s=0.2, hold_s=0.2)
        loop = LiveLoop(cfg, lambda m: None)
        for k in range(300):                      # 3 s of samples, then none: hold, then fallback
            loop.feed(k * DT, [b"600"])
            loop.tick(k * DT)
        late = [loop.tick(3.0 + k * DT, record=True) for k in range(600)]   # fallback from 3.4 s
        assert late[-1]["state"] == "fallback"
        # The drive decays with tau 0.3 s: 3.6 s after the fallback the legs are within 1e-5 of the stance.
        joints = np.array([[r["joints"][j] for j in spec.joint_names] for r in late[-100:]])
        if still:
            assert late[-1]["standing"] and np.ptp(joints, axis=0).max() < 1e-3
            assert joints[-1] == pytest.approx(neutral, abs=1e-3)        # the neutral stance, feet down
        else:
            assert not late[-1]["standing"] and np.ptp(joints, axis=0).max() > 0.2
        assert late[-1]["cpg_frequency_hz"] is not None                 # the network runs on either way


def test_commands_stop_turn_and_switch_gait_and_bad_ones_are_counted():
    logs = []
    loop = LiveLoop(LiveConfig(port="x", model="hexapod"), logs.append)
    for k in range(100):
        loop.feed(k * DT, [b"600"])
        loop.tick(k * DT)
    loop.command("turn=0.5")
    loop.command("gait=wave")                     # a gait the hexapod does not offer: refused
    loop.command("fly=1")
    loop.command("heading=30")
    for k in range(100, 300):
        loop.feed(k * DT, [b"600"])
        r = loop.tick(k * DT, record=True)
    assert r["gait"] == "tripod" and r["command_drive"]["right"] > r["command_drive"]["left"]
    assert r["bad_commands"] == 3 and len([m for m in logs if "refused" in m]) == 3
    assert any("command gait (of the hexapod) = 'wave' is not allowed; allowed: 'tripod'" in m for m in logs)
    loop.command("stop")
    for k in range(300, 500):
        loop.feed(k * DT, [b"600"])
        r = loop.tick(k * DT, record=True)
    assert abs(r["command_drive"]["left"]) < 0.01 and abs(r["command_drive"]["right"]) < 0.01


@pytest.mark.slow
def test_memory_stays_flat_over_a_long_run():
    def rss_mb():
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * 4096 / 1e6

    loop = LiveLoop(LiveConfig(port="x", model="quadruped"), lambda m: None)
    rss = []
    for k in range(30_000):                      # 300 s of 10 ms periods, a record every other period
        if k % 10 == 0:
            loop.feed(k * DT, [b"600"])
        loop.tick(k * DT, record=k % 2 == 0)
        if k in (5_000, 29_999):
            rss.append(rss_mb())
    # Kept spikes would grow by ~45 kB per s (4000 spikes/s x 12 bytes): ~11 MB over these 250 s.
    assert rss[1] - rss[0] < 1.0
    assert loop.ctrl._events == [] and len(loop.ctrl.motor.onsets_ms) <= 64


def test_live_cli_takes_commands_on_stdin_and_emits_joint_targets(tmp_path):
    import os
    import threading

    master, slave = os.openpty()
    cmd = [sys.executable, "-m", "scpg", "live", "--serial", os.ttyname(slave), "--model", "biped",
           "--duration-s", "5", "--commands", "stdin", "--output-rate-hz", "20", "--timeout-s", "2"]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    done, streaming, lines = threading.Event(), threading.Event(), []

    def feed():                       # a sensor: one reading per 20 ms until the run is over
        while not done.is_set():
            try:
                os.write(master, b"700\n")
            except OSError:
                return
            done.wait(0.02)           # a rate, not a deadline: it returns at once when the run ends

    def read():                       # every record, and an event once 1 s of the loop has streamed
        for line in proc.stdout:
            lines.append(line)
            if len(lines) == 20:
                streaming.set()
        streaming.set()               # the process ended (the assertion below says whether it streamed)

    threading.Thread(target=feed, daemon=True).start()
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    # The commands go in on an event: once the loop has streamed 1 s of its 5 s (20 records; the drive has
    # risen from 0 with its 0.3 s time constant), however long the process took to start on this machine.
    assert streaming.wait(timeout=120) and len(lines) >= 20, "the live loop did not start streaming"
    proc.stdin.write("stop\nspeed=oops\n")
    proc.stdin.flush()
    proc.stdin.close()
    proc.wait(timeout=120)
    done.set()
    reader.join(timeout=30)
    err = proc.stderr.read()
    os.close(master)
    os.close(slave)
    assert proc.returncode == 0, err
    records = [json.loads(line) for line in lines]
    assert records[19]["command_drive"]["left"] > 0.9              # walking before the commands
    assert set(records[-1]["joints"]) == {"hip_L", "knee_L", "hip_R", "knee_R"}
    assert records[-1]["command_drive"]["left"] < records[len(records) // 3]["command_drive"]["left"]
    assert records[-1]["bad_commands"] == 1 and "refused" in err


def test_a_stop_puts_the_legs_in_the_safe_state_at_once():
    """Ctrl-C or SIGTERM: the last record stands the robot (drives 0 now, not after the low-pass)."""
    loop, records, _ = run_loop(LiveConfig(port="x", model="quadruped", timeout_s=1.0), 2.0)
    assert records[-1]["command_drive"]["left"] > 0.9 and not records[-1]["standing"]
    last = loop.stop(2.0)
    assert last["state"] == "stopped" and last["standing"]
    assert last["command_drive"] == {"left": 0.0, "right": 0.0}


def test_a_wrong_channel_count_is_said_once_after_a_few_lines():
    logs = []
    loop = LiveLoop(LiveConfig(port="x", sample_format=SampleFormat(channels=4)), logs.append)
    for k in range(12):
        loop.feed(k * DT, [b"512"])
    warnings = [m for m in logs if "--channels" in m]
    assert len(warnings) == 1 and "1 value each and --channels is 4" in warnings[0] and "--channels 1" in warnings[0]
    assert loop.counts["garbage"] == 12
    good = LiveLoop(LiveConfig(port="x", sample_format=SampleFormat(channels=2)), logs.append)
    for k in range(12):
        good.feed(k * DT, [b"512,400"])
    assert len([m for m in logs if "--channels" in m]) == 1 and good.counts["valid"] == 12


def test_a_live_robot_takes_every_controller_knob_a_walk_takes():
    """``scpg live`` builds its controller from the same flags, by the same function, as ``scpg robot``:
    the preset, the backend, the conditioning and the mapping reach the running controller."""
    from dataclasses import replace

    from scpg.model.presets import preset
    from scpg.robot.config import WalkConfig
    from scpg.sensors.mapping import SensorMapping

    knobs = dict(preset="paper-v2", mapping="drive", sensor_gain=-1.0, sensor_offset_v=4.5, lock_guard="clamp",
                 seed=3)
    cfg = LiveConfig(port="x", model="ant", sample_format=SampleFormat(kind="volts"), **knobs)
    walk = WalkConfig(model="ant", **knobs).controller().resolved(robot_spec("ant"))
    live = cfg.controller()
    # The same record apart from what a live session is: no spikes kept, the FSR read every control period.
    assert live == replace(walk, keep_spikes=False, sensors=replace(walk.sensors, rate_hz=1000.0 / cfg.period_ms))
    loop, records, _ = run_loop(cfg, 1.0, volts_line=b"1.0")
    ctrl = loop.ctrl
    assert ctrl.network == preset("paper-v2") and ctrl.params.mapping == "drive" and ctrl.guard.action == "clamp"
    # 1 V read, conditioned to 4.5 - 1 = 3.5 V: Ref runs at the paper mapping's rate of 3.5 V, not of 1 V.
    assert records[-1]["voltage_v"] == 1.0
    assert records[-1]["ref_rate_hz"] == pytest.approx(float(SensorMapping().rate_hz(3.5)))
    assert records[-1]["ref_rate_hz"] > float(SensorMapping().rate_hz(1.0)) + 50.0


@pytest.mark.parametrize("field, value, needle", [
    ("backend", "nest", "backend = 'nest' is not allowed; allowed: "),
    ("preset", "paper-v9", "preset = 'paper-v9' is not allowed; allowed: 'paper', 'paper-v3', 'paper-v2', 'paper-v1'"),
    ("mapping", "wave", "mapping = 'wave' is not allowed; allowed: 'phase', 'drive'"),
    ("sensor_gain", float("nan"), "sensor_gain = nan is not a number; allowed: [-20, 20]"),
])
def test_live_controller_knobs_are_checked_like_a_walks(field, value, needle):
    from scpg.errors import ConfigError

    with pytest.raises(ConfigError, match=re.escape(needle)):
        LiveConfig(port="x", model="quadruped", **{field: value})


def test_live_help_offers_the_controller_flags():
    out = subprocess.run([sys.executable, "-m", "scpg", "live", "--help"], capture_output=True, text=True,
                         check=True).stdout
    for flag in ("--preset", "--backend", "--sensor-gain", "--sensor-offset-v", "--mapping", "--lock-guard"):
        assert flag in out, flag


def test_a_recording_that_cannot_be_written_is_said_once_and_the_session_goes_on(tmp_path):
    """A full disk (or ulimit -f) while recording: one line at once, the control loop keeps its records."""
    import errno

    from scpg.robot.hardware.live import _finish_recording, _McapSession

    class FullDisk:
        path = tmp_path / ".s.mcap.partial"

        def __getattr__(self, name):
            def write(*args):
                raise OSError(errno.ENOSPC, "No space left on device")
            return write

    logs = []
    session = _McapSession(FullDisk(), logs.append)
    loop, records, _ = run_loop(LiveConfig(port="x", model="quadruped"), 1.0)
    for r in records:
        session.write(r)                       # every record of a second: the first fails, the rest are skipped
    assert len(logs) == 1 and "recording stopped: the disk is full" in logs[0] and "the session goes on" in logs[0]
    assert loop.steps == 100
    earlier = tmp_path / "s.mcap"
    earlier.write_bytes(b"earlier")
    FullDisk.path.write_bytes(b"partial")
    _finish_recording(FullDisk(), str(earlier), logs.append)   # its close fails too: the earlier file is kept
    assert earlier.read_bytes() == b"earlier" and not FullDisk.path.exists() and "dropped" in logs[-1]
