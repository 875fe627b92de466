"""Closed-loop speed: how much faster than real time each robot walks, and the peer in the same run.

For every robot (no video), ``--repeats`` walks of ``--seconds`` of robot time under
the closed-loop sCPG on the built-in engine, timed around the control loop only
(environment and network built beforehand), three ways: ``walk`` (what ``scpg robot
--no-video`` runs: the runner's loop with its per-step traces), through the runner's
``env.advance`` alone (the same physics and controller, no traces) and through the
Gymnasium API (``env.step``: observation, reward and the wrapper chain).
Reported: the real-time factor (robot seconds per wall second, median) and, for the
``advance`` path, the share of the loop spent in the network (the session's ``advance``
calls) and in the physics (MuJoCo's ``do_simulation``), and the floor those two set: the
real-time factor of a loop that did nothing else (robot seconds / their time). Then :func:`floors`:
the loop against MuJoCo alone (``mujoco.rollout`` of the walk's controls) and the network alone, in the
same process.

The peer is Brian 2 (runtime, numpy target) in the same loop: ``scpg.backends.brian``'s
streaming session runs one ``Network.run`` per control step, with exactly the same
sensor spikes, so its walk is identical to the native one (checked here: same
trajectory). One walk of ``--peer-seconds`` per repeat, on the biped, whose control
period (10 ms) gives the fewest runs per robot second. Also timed: one walk with
video at 25 fps, 480 x 360.

``--before SRC`` also times ``walk`` from another checkout's ``src`` folder (a worktree of an
older commit, its ahead-of-time build made), in a fresh process per walk, interleaved with
this version's.

    python benchmarks/bench_robot.py [--repeats 5] [--seconds 10] [--peer-seconds 1] [--before OLD/src]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_engine import machine, python_speed_ms  # noqa: E402
from scpg.robot.simulation.run import WalkConfig, walk  # noqa: E402
from scpg.robot.specs import ROBOTS, robot_names  # noqa: E402


def timed_parts(model: str, seconds: float, backend: str = "native", path: str = "advance") -> dict:
    """One walk (``path``: ``step``, the Gymnasium API, or ``advance``, the runner's) with the network and
    the physics timed separately."""
    from scpg.robot.compose import ControllerConfig
    from scpg.robot.simulation.env import make_robot_env

    env = make_robot_env(model, controller=ControllerConfig(seed=1, backend=backend))
    env.reset(seed=1)
    env.controller.warm_up()
    session = env.controller.session
    spent = {"network": 0.0, "physics": 0.0}

    def clock(name, fn):
        def wrapped(*a, **k):
            t = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                spent[name] += time.perf_counter() - t
        return wrapped

    session.advance = clock("network", session.advance)
    if hasattr(session, "stream"):                 # a chunk in one call: the native engine's closed-loop path
        session.stream = clock("network", session.stream)
    base = env.unwrapped
    if path == "step":
        env.env.step = clock("physics", env.env.step)
    else:
        base.do_simulation = clock("physics", base.do_simulation)
    step = env.step if path == "step" else env.advance
    n = int(round(seconds / env.dt))
    t0 = time.perf_counter()
    for _ in range(n):
        step(None)
    wall = time.perf_counter() - t0
    return {"rtf": seconds / wall, "network": spent["network"] / wall, "physics": spent["physics"] / wall,
            "floor": seconds / (spent["network"] + spent["physics"]), "x": float(env.body_position()[0])}


def floors(model: str, seconds: float, repeats: int = 3) -> dict:
    """The loop against what it cannot do without, in the same process: one walk through the runner's
    ``env.advance`` (timed), then MuJoCo alone (``mujoco.rollout`` of that walk's controls, every physics
    step's, from the same initial state: no Python between steps) and the network alone (a fresh session
    of the same seed given the walk's own ``advance`` calls, in order). Real-time factors; min of ``repeats``
    for the two floors."""
    import mujoco
    from mujoco import rollout

    from scpg.robot.compose import ControllerConfig
    from scpg.robot.simulation.env import make_robot_env

    def fresh():
        env = make_robot_env(model, controller=ControllerConfig(seed=1))
        env.reset(seed=1)
        env.controller.warm_up()
        return env

    env = fresh()
    m, d = env.unwrapped.model, env.unwrapped.data
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(m, kind))
    mujoco.mj_getState(m, d, state0, kind)
    n = int(round(seconds / env.dt))
    t0 = time.perf_counter()
    for _ in range(n):
        env.advance(None)
    loop = time.perf_counter() - t0

    env = fresh()                                  # the same walk again, its controls and network calls kept,
    env._compiled_physics = None                   # on the Python paths (the same numbers, tested): the physics
    env.controller._streams = False                # through mujoco.mj_step, the network through advance
    controls, calls = [], []
    step, advance = mujoco.mj_step, env.controller.session.advance

    def kept_step(mm, dd, nstep=1):
        controls.extend([dd.ctrl.copy()] * nstep)
        step(mm, dd, nstep)

    def kept_advance(k, **kw):
        calls.append((k, {key: np.array(v, copy=True) if isinstance(v, np.ndarray) else v for key, v in kw.items()}))
        return advance(k, **kw)

    mujoco.mj_step, env.controller.session.advance = kept_step, kept_advance
    try:
        for _ in range(n):
            env.advance(None)
    finally:
        mujoco.mj_step = step
    control = np.array(controls)[None]
    data = mujoco.MjData(m)
    physics, network = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        rollout.rollout(m, data, state0[None], control)
        physics.append(time.perf_counter() - t0)
        session = fresh().controller.session
        a, b = session.slices["A"], session.slices["B"]
        t0 = time.perf_counter()
        for k, kw in calls:                        # as the loop runs it: a chunk in one call where it can
            if set(kw) != {"rate_hz"} or session.stream(k, kw["rate_hz"], a, b) is None:
                session.advance(k, **kw)
        network.append(time.perf_counter() - t0)
    mj, net = min(physics), min(network)
    return {"loop": seconds / loop, "mujoco": seconds / mj, "network": seconds / net, "vs_mujoco": mj / loop,
            "vs_floor": (mj + net) / loop, "physics_steps": control.shape[1]}


def floors_section(args, models) -> list[str]:
    """The markdown section of :func:`floors` for ``models``, ``args.repeats`` walks of ``args.seconds`` each."""
    lines = ["", f"## The loop against MuJoCo alone and the network alone ({args.seconds:g} s, the same process)", "",
             f"Machine: {machine()}; `sum(range(10**7))` takes {python_speed_ms():.0f} ms here. "
             f"`python benchmarks/bench_robot.py --floors-only --repeats {args.repeats} --seconds {args.seconds:g}`. "
             "Per robot: one walk through the runner's `env.advance`; MuJoCo alone is `mujoco.rollout` of that walk's "
             "controls (every physics step's) from its initial state, no Python between steps; the network alone "
             "is a fresh session given the walk's own `advance` calls. Real-time factors, median over the repeats "
             "(each floor the min of 3 in its repeat). The issue's bar: loop ÷ MuJoCo alone ≥ 0.5; its goal: "
             "loop ÷ (MuJoCo + network) ≥ 0.8.", "",
             "| robot | physics steps | loop | MuJoCo alone | network alone | loop ÷ MuJoCo alone "
             "| loop ÷ (MuJoCo + network) |", "|---|---:|---:|---:|---:|---:|---:|"]
    for model in models:
        runs = [floors(model, args.seconds) for _ in range(args.repeats)]
        med = {k: statistics.median(r[k] for r in runs) for k in ("loop", "mujoco", "network", "vs_mujoco", "vs_floor")}
        row = (f"| {model} | {runs[0]['physics_steps']} | {med['loop']:.1f}× | {med['mujoco']:.1f}× | "
               f"{med['network']:.0f}× | {med['vs_mujoco']:.2f} (min {min(r['vs_mujoco'] for r in runs):.2f}) | "
               f"{med['vs_floor']:.2f} |")
        print(row, flush=True)
        lines.append(row)
    return lines


def walk_rtf(model: str, seconds: float) -> float:
    """Real-time factor of one ``walk`` (``scpg robot --no-video``'s loop, traces included)."""
    return seconds / walk(WalkConfig(model, seconds, seed=1)).loop_wall_s


#: One ``walk`` timed in a fresh process (after a short untimed one): its real-time factor on stdout.
WALK_IN_PROCESS = """
import sys
from scpg.robot.simulation.run import WalkConfig, walk
model, seconds = sys.argv[1], float(sys.argv[2])
walk(WalkConfig(model, 0.5, seed=1))
print(seconds / walk(WalkConfig(model, seconds, seed=1)).loop_wall_s)
"""


def walk_rtf_of(src: str | None, model: str, seconds: float) -> float:
    """:func:`walk_rtf` in a fresh process on the package in ``src`` (None: this checkout's)."""
    env = dict(os.environ)
    if src:
        env["PYTHONPATH"] = str(Path(src).resolve())
    out = subprocess.run([sys.executable, "-c", WALK_IN_PROCESS, model, str(seconds)], env=env, check=True,
                         capture_output=True, text=True, cwd=Path(__file__).parent)
    return float(out.stdout.split()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--peer-seconds", type=float, default=1.0)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "robot.md")
    ap.add_argument("--before", help="another checkout's src folder: its walk timed in the same run")
    ap.add_argument("--floors-only", action="store_true",
                    help="only the loop against MuJoCo alone and the network alone, every registered robot, "
                         "appended to --out's file as its own section")
    args = ap.parse_args()
    if args.floors_only:
        lines = floors_section(args, robot_names())
        text = args.out.read_text() if args.out.exists() else ""
        head = "## The loop against MuJoCo alone"
        text = text[:text.index(head)].rstrip() + "\n" if head in text else text
        args.out.write_text(text + "\n" + "\n".join(lines).lstrip("\n") + "\n")
        print("\n".join(lines))
        return

    lines = ["# Closed-loop speed", "", f"Machine: {machine()}; `sum(range(10**7))` takes {python_speed_ms():.0f} ms "
             "here (the machine's speed in this run).", "",
             f"`python benchmarks/bench_robot.py --repeats {args.repeats} --seconds {args.seconds:g} "
             f"--peer-seconds {args.peer_seconds:g}{' --before OLD/src' if args.before else ''}`; medians of {args.repeats} walks, interleaved by robot.", "",
             "| robot | control period (ms) | real-time factor, `walk` (traces), median (min–max) "
             "| runner (`advance`), median | network share | physics share | floor: network + physics alone "
             "| Gymnasium `step`, median |",
             "|---|---|---|---|---|---|---|---|"]
    parts = {m: [] for m in ROBOTS}
    gym_parts = {m: [] for m in ROBOTS}
    walks = {m: [] for m in ROBOTS}
    for model in ROBOTS:                   # the first walk of a process loads what it compiles: not timed
        walk_rtf(model, 0.5)
    for _ in range(args.repeats):
        for model in ROBOTS:
            walks[model].append(walk_rtf(model, args.seconds))
            parts[model].append(timed_parts(model, args.seconds))
            gym_parts[model].append(timed_parts(model, args.seconds, path="step"))
    for model, runs in parts.items():
        rtf = walks[model]
        row = (f"| {model} | {ROBOTS[model].control_dt_s * 1000:g} | {statistics.median(rtf):.1f}× "
               f"({min(rtf):.1f}–{max(rtf):.1f}) | {statistics.median(r['rtf'] for r in runs):.1f}× | "
               f"{100 * statistics.median(r['network'] for r in runs):.0f} % | "
               f"{100 * statistics.median(r['physics'] for r in runs):.0f} % | "
               f"{statistics.median(r['floor'] for r in runs):.0f}× | "
               f"{statistics.median(r['rtf'] for r in gym_parts[model]):.1f}× |")
        print(row, flush=True)
        lines.append(row)
    lines += ["", "Targets: at least 20× real time headless for every robot (issue 12); at least 60× for the "
              "Ant (issue 16, when it was `--model quadruped`); 100× through `scpg robot --no-video` (issue 29: "
              "the floor column is what MuJoCo's own steps and the network leave for it)."]
    if args.before:
        lines += ["", f"## Before and after: `walk`, {args.seconds:g} s, a fresh process per walk, interleaved", "",
                  "| robot | before (`--before`), median | this version, median | speed-up |", "|---|---|---|---|"]
        for model in ROBOTS:
            old, new = [], []
            for _ in range(args.repeats):
                old.append(walk_rtf_of(args.before, model, args.seconds))
                new.append(walk_rtf_of(None, model, args.seconds))
            row = (f"| {model} | {statistics.median(old):.1f}× | {statistics.median(new):.1f}× | "
                   f"{statistics.median(new) / statistics.median(old):.2f}× |")
            print(row, flush=True)
            lines.append(row)

    lines += floors_section(args, ROBOTS)

    native, brian, same = [], [], []
    for _ in range(max(1, min(args.repeats, 3))):
        a = walk(WalkConfig("biped", args.peer_seconds, seed=3))
        b = walk(WalkConfig("biped", args.peer_seconds, seed=3, backend="brian2"))
        native.append(args.peer_seconds / a.loop_wall_s)
        brian.append(args.peer_seconds / b.loop_wall_s)
        same.append(bool(np.array_equal(a.traces["x_m"], b.traces["x_m"])))
    rn, rb = statistics.median(native), statistics.median(brian)
    lines += ["", f"## Peer: Brian 2 (numpy runtime) in the same loop, biped, {args.peer_seconds:g} s walks", "",
              "| network simulator | real-time factor (median) | identical walk |", "|---|---|---|",
              f"| native | {rn:.1f}× | |", f"| Brian 2 numpy | {rb:.3f}× | {all(same)} |", "",
              f"Native is **{rn / rb:.0f}×** faster than Brian 2 in closed loop (one `Network.run` per 10 ms "
              "control step is Brian's fixed cost, not its integration)."]
    print(lines[-1], flush=True)

    w = walk(WalkConfig("quadruped", 4.0, seed=1, video=True))
    lines += ["", f"With video (quadruped, 25 fps, 480 × 360, EGL): {4.0 / w.loop_wall_s:.2f}× real time "
              f"({len(w.frames)} frames; rendering dominates)."]
    print(lines[-1])
    args.out.write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
