"""Behaviour hashes of a fixed set of walks and a live session: a refactor of the robot side proves itself by
leaving every one unchanged.

``python tests/regression/behaviour_hashes.py --write FILE`` records them; ``--check FILE`` recomputes them and
lists the cases that moved (exit 1). The hashes are of the raw bytes of every trace and of the network's
spikes, so they hold on one machine and build (MuJoCo and numpy's vector maths may round differently
elsewhere): record before the change, check after, on the same machine.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys

import numpy as np

#: name -> the WalkConfig fields of one walk (3 s of robot time each).
WALKS = {
    "quadruped": {"model": "quadruped"},
    "hexapod": {"model": "hexapod"},
    "biped": {"model": "biped"},
    "ant-drive": {"model": "ant"},
    "quadruped-reflexes-full": {"model": "quadruped", "reflexes": "full", "roughness_m": 0.01},
    "hexapod-reflexes-load-payload": {"model": "hexapod", "reflexes": "load", "payload_kg": 0.5},
    "quadruped-commands": {"model": "quadruped", "commands": "1:turn=0.5;2:gait=walk,speed=0.6"},
    "biped-open-loop": {"model": "biped", "open_loop_voltage_v": 3.0},
    "quadruped-clamp-guard-gain": {"model": "quadruped", "lock_guard": "clamp", "sensor_gain": -1.0,
                                   "sensor_offset_v": 4.0, "preset": "paper-v2"},
    "hexapod-heading-fall-guard": {"model": "hexapod", "heading_deg": 20.0, "fall_guard": "stand", "slope_deg": 5.0},
    "phantomx": {"model": "phantomx"},
    "phantomx-turn-reflexes": {"model": "phantomx", "commands": "1:turn=0.6", "reflexes": "full"},
    "ant-phase-turn": {"model": "ant", "commands": "1:turn=-0.5"},
}


def _digest(arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


def walk_hashes(name: str, fields: dict, duration_s: float = 3.0) -> dict:
    from scpg.robot import WalkConfig
    from scpg.robot.simulation.run import walk

    w = walk(WalkConfig(duration_s=duration_s, seed=2, **fields))
    spikes = w.network_result.spikes
    return {"traces": _digest(w.traces[k] for k in sorted(w.traces)),
            "spikes": _digest((spikes.times_ms, spikes.senders)), "falls": w.falls,
            "lockups": len(w.lockups)}


def live_hash(n_ticks: int = 600) -> dict:
    """A live loop fed a deterministic 4-channel volt signal (no port, no clock): its records' digest."""
    from scpg.robot.hardware.live import LiveConfig, LiveLoop
    from scpg.sensors.serial_fsr import SampleFormat

    cfg = LiveConfig(port="none", model="quadruped", sample_format=SampleFormat(kind="volts", channels=4))
    loop = LiveLoop(cfg, lambda _m: None)
    h = hashlib.sha256()
    for k in range(n_ticks):
        now = k * loop.dt_s
        if 50 <= k < 400:                      # a sample a tick, then silence (hold, then fallback)
            v = 2.5 + 2.0 * np.sin(2 * np.pi * now)
            loop.feed(now, [(",".join(f"{v + 0.1 * i:.4f}" for i in range(4))).encode()])
        rec = loop.tick(now, record=True)
        h.update(json.dumps(rec, sort_keys=True).encode())
    return {"records": h.hexdigest()[:16]}


def all_hashes() -> dict:
    out = {name: walk_hashes(name, fields) for name, fields in WALKS.items()}
    out["live-quadruped"] = live_hash()
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", metavar="FILE")
    g.add_argument("--check", metavar="FILE")
    args = p.parse_args(argv)
    now = all_hashes()
    if args.write:
        with open(args.write, "w") as fh:
            json.dump(now, fh, indent=1, sort_keys=True)
        print(json.dumps(now, indent=1, sort_keys=True))
        return 0
    with open(args.check) as fh:
        before = json.load(fh)
    moved = {k: (before.get(k), v) for k, v in now.items() if before.get(k) != v}
    for k, (b, a) in moved.items():
        print(f"MOVED {k}: {b} -> {a}")
    print(f"{len(now) - len(moved)} of {len(now)} cases unchanged")
    return 1 if moved else 0


if __name__ == "__main__":
    sys.exit(main())
