"""``scpg robot``: one closed-loop walk, recorded, summarised, plotted and filmed.

:func:`walk` runs a robot under the sCPG for ``duration_s`` of robot time and keeps
per-control-step traces. After a fall it counts the fall, puts the robot back
(the network keeps running) and goes on, so ``distance_m`` adds up the walking
before and after. ``realtime=True`` paces the loop against the wall clock and
counts the control steps that finished after their deadline.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from scpg.analysis.bursts import RhythmCriteria, switch_frequency_hz
from scpg.analysis.summary import _json_safe, population_bursts, summarize, time_resolved_frequency
from scpg.errors import ConfigError
from scpg.model.network import HALF_CENTRE
from scpg.outputs import check_room, staged
from scpg.robot.config import FALL_GUARD_FALLS, FALL_GUARD_WINDOW_S, WalkConfig
from scpg.robot.control.pacing import Pacer
from scpg.robot.control.pattern import parse_commands
from scpg.robot.simulation.env import make_robot_env
from scpg.robot.simulation.gait_quality import gait_quality, path_quality
from scpg.robot.specs import ROBOTS

#: Network transient excluded from the whole-run CPG frequency, ms of network time.
TRANSIENT_MS = 300.0
#: Sliding window of the plotted CPG frequency, ms of network time.
FREQUENCY_WINDOW_MS = 2000.0


@dataclass
class Walk:
    """What a walk recorded: traces (one row per control step), the network run, frames and timing."""

    config: WalkConfig
    traces: dict[str, np.ndarray]
    network_result: object
    leg_names: tuple[str, ...]
    groups: tuple[str, ...]
    time_scale: float
    falls: int
    distance_m: float
    loop_wall_s: float
    frames: list = field(default_factory=list)
    missed_deadlines: int = 0
    max_lateness_ms: float = 0.0
    max_step_compute_ms: float = 0.0
    missed_at_s: list = field(default_factory=list)
    lockups: list = field(default_factory=list)
    mass_kg: float = 0.0
    gaits: list = field(default_factory=list)
    fall_steps: list = field(default_factory=list)    # control steps after which the robot was put back
    reflex_counts: dict | None = None                 # what the reflexes did (None: none ran)
    stood_at_s: float | None = None                   # when the fall guard made the robot stand (None: never)


class TraceRecorder:
    """One row per control step of what a walk is judged by (robot frame: x from the start, summed over falls)."""

    def __init__(self, n_steps: int, n_legs: int, n_joints: int | None = None):
        self.traces = {k: np.zeros(n_steps) for k in ("t_s", "x_m", "y_m", "z_m", "voltage_v", "fsr_voltage_v",
                                                      "ref_rate_hz", "drive_a", "phase_a_rad")}
        self.traces["foot_force_n"] = np.zeros((n_steps, n_legs))
        self.traces["lift_q_rad"] = np.zeros((n_steps, n_legs))
        self.traces["hip_q_rad"] = np.zeros((n_steps, n_legs))
        self.traces["foot_xyz_m"] = np.zeros((n_steps, n_legs, 3))
        for k in ("yaw_rad", "roll_rad", "pitch_rad", "power_w", "drive_left", "drive_right", "cpg_frequency_hz"):
            self.traces[k] = np.zeros(n_steps)
        self.traces["target_q_rad"] = np.zeros((n_steps, n_joints or 2 * n_legs))
        self.traces["q_rad"] = np.zeros((n_steps, n_joints or 2 * n_legs))     # measured, the targets' order
        self._n = 2 * n_legs
        self.traces["foot_fsr_v"] = np.zeros((n_steps, n_legs))
        self.traces["phase_b_rad"] = np.zeros(n_steps)

    def record(self, k: int, t_s: float, x_m: float, env) -> None:
        """Row ``k``: robot time (s), the body's x along the walk (m), and the rest read from ``env``."""
        tr, ctrl = self.traces, env.controller
        pos = env.body_position()
        tr["t_s"][k] = t_s
        tr["x_m"][k], tr["y_m"][k], tr["z_m"][k] = x_m, pos[1], pos[2]
        tr["voltage_v"][k], tr["ref_rate_hz"][k] = ctrl.voltage_v, ctrl.ref_rate_hz    # as ctrl.state() has them
        tr["fsr_voltage_v"][k] = ctrl.fsr_voltage_v
        tr["drive_a"][k] = ctrl.motor.drive(HALF_CENTRE[0])[0]
        tr["phase_a_rad"][k] = ctrl.motor.phase_rad(HALF_CENTRE[0])
        tr["foot_force_n"][k] = env.foot_forces
        q = env.joint_angles()
        tr["hip_q_rad"][k], tr["lift_q_rad"][k] = q[0:self._n:2], q[1:self._n:2]
        tr["q_rad"][k] = q
        tr["foot_xyz_m"][k] = env.foot_positions()
        tr["yaw_rad"][k] = env.body_yaw()
        tr["roll_rad"][k], tr["pitch_rad"][k] = env.body_attitude()
        tr["power_w"][k] = env.actuator_power()
        tr["drive_left"][k], tr["drive_right"][k] = ctrl.drive.left, ctrl.drive.right
        tr["target_q_rad"][k] = env.targets
        tr["foot_fsr_v"][k] = env.sensors.voltages_v         # each foot's FSR at this step's reading, before the mean
        tr["phase_b_rad"][k] = ctrl.motor.phase_rad(HALF_CENTRE[1])
        tr["cpg_frequency_hz"][k] = ctrl.motor.frequency_hz()     # online, network time; NaN before two bursts


class FallHandler:
    """After a fall: count it, put the robot back (the network keeps running) and keep x adding up."""

    def __init__(self, env, seed: int):
        self.env, self.seed, self.falls = env, seed, 0
        self.x_start = float(env.body_position()[0])
        self.x_offset = 0.0

    def x_m(self) -> float:
        """The body's x along the whole walk, m from the start."""
        return float(self.env.body_position()[0]) + self.x_offset - self.x_start

    def fell(self) -> None:
        self.falls += 1
        self.x_offset += float(self.env.body_position()[0])
        self.env.reset(seed=self.seed + self.falls, options={"keep_network": True})
        self.x_offset -= float(self.env.body_position()[0])


def walk_memory_bytes(config: WalkConfig, n_steps: int, n_legs: int, n_cells: int, time_scale: float) -> float:
    """What a walk holds until it ends (bytes): its traces, the network's spikes (at the recording bound
    of :data:`scpg.instantiation.RECORDING_RATE_BOUND_HZ`, 16 bytes each while kept) and the video frames."""
    from scpg.instantiation import RECORDING_RATE_BOUND_HZ

    traces = n_steps * 8 * (17 + 13 * n_legs)      # scalars, and per leg up to three joints measured and targeted
    spikes = n_cells * RECORDING_RATE_BOUND_HZ * config.duration_s / time_scale * 16
    frames = config.video * config.duration_s * config.video_fps * config.width * config.height * 3
    return traces + spikes + frames


def check_walk_memory(config: WalkConfig, env) -> None:
    """Refuse, before it starts, a walk whose recording would not fit in memory (the limit in the message)."""
    from scpg.model.connectivity import memory_limit_bytes

    ctrl = env.controller
    n = max(1, int(round(config.duration_s / env.dt)))
    need = walk_memory_bytes(config, n, len(env.robot.legs), sum(p.size for p in ctrl.network.populations),
                             ctrl.timing.time_scale)
    limit = memory_limit_bytes()
    if need > limit:
        raise ConfigError(f"duration_s = {config.duration_s:g} would hold about {need / 2**30:.3g} GiB of traces, "
                          f"{'spikes and video frames' if config.video else 'and spikes'}; allowed: at most {limit / 2**30:.3g} "
                          "GiB (80 % of the available memory, or SCPG_MEMORY_LIMIT_GB): a shorter walk"
                          + (", or no video" if config.video else ""))


def walk(config: WalkConfig, progress: bool = False) -> Walk:
    """Run one closed-loop walk and return its recording (refused first if it would not fit in memory)."""
    parts = config.parts()
    env = make_robot_env(parts.body, parts.world, parts.controller, parts.camera)
    check_walk_memory(config, env)
    ctrl, camera = env.controller, parts.camera
    env.set_command(config.speed, config.turn, config.heading_deg)
    schedule = list(parse_commands(config.commands))
    dt = env.dt
    n = max(1, int(round(config.duration_s / dt)))
    recorder = TraceRecorder(n, len(env.robot.legs), len(env.robot.joint_names))
    tr = recorder.traces
    env.reset(seed=config.seed)
    falls = FallHandler(env, config.seed)
    frames, next_frame = [], 0.0
    if camera is not None:                # frame 0; also opens the GL context before the clock starts
        frames.append(env.render())
        next_frame = 1.0 / camera.fps
    ctrl.warm_up()
    pacer = Pacer(dt) if parts.pacing.realtime else None
    compute = 0.0
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=n, unit="step", desc=f"{config.model} walk", leave=False)
    t_wall = time.perf_counter()
    if pacer is not None:
        pacer.t0 = t_wall
    gaits = [(0.0, ctrl.gait)]
    fall_steps: list[int] = []
    stood_at = None
    for k in range(n):
        t_step = time.perf_counter()
        while schedule and schedule[0][0] <= k * dt + 1e-9:
            fields_ = schedule.pop(0)[1]
            if "gait" in fields_:
                env.set_gait(fields_["gait"])
                gaits.append((k * dt, fields_["gait"]))
            if fields_.keys() - {"gait"}:
                env.steering.apply(fields_)
                env.set_command()
        terminated = env.advance()
        recorder.record(k, (k + 1) * dt, falls.x_m(), env)
        if camera is not None and tr["t_s"][k] >= next_frame:
            frames.append(env.render())
            next_frame += 1.0 / camera.fps
        if terminated:
            falls.fell()
            fall_steps.append(k)
            recent = [j for j in fall_steps if (k - j) * dt < FALL_GUARD_WINDOW_S]
            if config.fall_guard == "stand" and stood_at is None and len(recent) >= FALL_GUARD_FALLS:
                stood_at = (k + 1) * dt          # it keeps falling: stand, every foot down, and stay standing
                schedule.clear()
                env.steering.heading_deg = None
                env.set_command(speed=0.0)
        if pacer is not None:
            compute = max(compute, time.perf_counter() - t_step)   # this step's own work, to tell it from OS stalls
            pacer.wait(tr["t_s"][k])
        if bar is not None and k % 200 == 0:
            bar.update(min(200, n - k))
    loop_wall = time.perf_counter() - t_wall
    if bar is not None:
        bar.close()
    env.close()
    missed = (pacer.missed, pacer.max_lateness_s, pacer.missed_at_s) if pacer is not None else (0, 0.0, [])
    return Walk(config, tr, ctrl.result(), tuple(l.name for l in env.robot.legs), ctrl.groups,
                ctrl.timing.time_scale, falls.falls, float(tr["x_m"][-1]), loop_wall, frames, missed[0],
                missed[1] * 1000.0, compute * 1000.0, missed[2], list(ctrl.lockups), env.mass_kg, gaits,
                fall_steps, ctrl.reflexes.counts.to_json() if ctrl.reflexes is not None else None, stood_at)


#: After a fall the robot has *recovered* when it moves this far (m, horizontally) within RECOVERY_S without falling again.
RECOVERY_M = 0.1
RECOVERY_S = 3.0


def fall_response(w: Walk) -> dict:
    """What followed each fall: the simulation puts the robot back on its feet (the network keeps running);
    ``recovered`` counts the falls after which it walked again (:data:`RECOVERY_M` within :data:`RECOVERY_S`
    with no other fall), ``t_s`` lists when each fall came; with ``fall_guard = "stand"``, ``stood_at_s`` is when
    the guard made it stand (None: it never did)."""
    t, x, y = w.traces["t_s"], w.traces["x_m"], w.traces["y_m"]
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    window = int(round(RECOVERY_S / dt))
    recovered = 0
    for i, k in enumerate(w.fall_steps):
        end = k + 1 + window
        if end >= len(t) or (i + 1 < len(w.fall_steps) and w.fall_steps[i + 1] < end):
            continue
        recovered += bool(np.hypot(x[end] - x[k + 1], y[end] - y[k + 1]) >= RECOVERY_M)
    return {"falls": len(w.fall_steps), "recovered": recovered, "action": "put back on its feet",
            "t_s": [float(t[k]) for k in w.fall_steps], "guard": w.config.fall_guard, "stood_at_s": w.stood_at_s}


def gait_correlations(w: Walk) -> dict[str, float]:
    """Mean correlation of the feet's heights within each leg group and across groups.

    The feet's heights (m, MuJoCo's world z) are what a leg's lift does, whatever joints make
    it (a hip-yaw leg's lift joint, or a sagittal leg's knee that also bends in stance). A
    positive value means "raised together". A working two-group gait has within > 0 > across.
    """
    half = len(w.traces["t_s"]) // 4   # skip the first quarter: start-up
    c = np.corrcoef(w.traces["foot_xyz_m"][half:, :, 2].T)
    within, across = [], []
    for i in range(len(w.groups)):
        for j in range(i + 1, len(w.groups)):
            (within if w.groups[i] == w.groups[j] else across).append(c[i, j])
    return {"within_group": float(np.mean(within)) if within else float("nan"),
            "across_groups": float(np.mean(across))}


def summarize_walk(w: Walk, bursts: dict | None = None) -> dict:
    """Distance (m), mean speed (m/s), CPG frequency (Hz, network time), falls, sensor means, speed factor.

    ``bursts`` (:func:`~scpg.analysis.summary.population_bursts` of the network run) avoids detecting them again.
    """
    cfg = w.config
    bursts = bursts or population_bursts(w.network_result.spikes)
    net = summarize(w.network_result, TRANSIENT_MS, bursts=bursts)
    # A locked network (a tonic or silent half-centre, no A/B switch for max_gap_ms, or A and B bursting in
    # phase: alternation under 0.5) can still burst: its bursts per second are not a rhythm the legs follow.
    # Its frequency is then the rate of clean A/B switches, which is what moves the legs (about 0 for a
    # frozen walk); ``burst_frequency_hz`` keeps the count of bursts.
    rh, crit = net.rhythm, RhythmCriteria()
    locked = rh is not None and bool(rh.tonic or rh.silent or rh.longest_gap_ms > crit.max_gap_ms
                                     or rh.alternation < 0.5)
    f_cpg = (switch_frequency_hz(*(bursts[p] for p in HALF_CENTRE), TRANSIENT_MS, w.network_result.spikes.duration_ms)
             if locked else net.frequency_hz)
    duration = float(w.traces["t_s"][-1])
    start = len(w.traces["t_s"]) // 10
    path = path_quality(w.traces["x_m"], w.traces["y_m"], w.traces["yaw_rad"], float(w.traces["t_s"][0]),
                        tuple(k + 1 for k in w.fall_steps))
    quality = gait_quality(w.traces, w.leg_names, w.mass_kg, float(w.traces["t_s"][0]), start)
    out = {
        "model": cfg.model, "robot": ROBOTS[cfg.model].notes, "seed": cfg.seed, "duration_s": duration,
        "backend": cfg.backend,
        "closed_loop": cfg.open_loop_voltage_v is None, "open_loop_voltage_v": cfg.open_loop_voltage_v,
        "payload_kg": cfg.payload_kg, "friction": cfg.friction, "slope_deg": cfg.slope_deg,
        "roughness_m": cfg.roughness_m,
        "gaits": [{"t_s": t, "gait": g} for t, g in w.gaits],
        "commands": {"speed": cfg.speed, "turn": cfg.turn, "heading_deg": cfg.heading_deg,
                     "schedule": [{"t_s": t, **f} for t, f in parse_commands(cfg.commands)]},
        "distance_m": w.distance_m, "mean_speed_m_s": w.distance_m / duration,
        "lateral_drift_m": float(w.traces["y_m"][-1] - w.traces["y_m"][0]),
        # along the path, for turns and backward walks too (distance_m and mean_speed_m_s count +x only)
        **path,
        "falls": w.falls,
        # the worst leg's stance slip over the path walked (slip_fraction in gait_quality counts +x only)
        "path_slip_fraction": (max((l["slip_m"] for l in quality["legs"].values()), default=0.0) / path["path_length_m"]
                               if path["path_length_m"] > 0.01 else None),
        # the mechanical cost of transport over the path walked (cost_of_transport in gait_quality counts +x only)
        "path_cost_of_transport": (quality["mechanical_energy_j"] / (w.mass_kg * 9.81 * path["path_length_m"])
                                   if path["path_length_m"] > 0.01 else None),
        "roll_p95_deg": float(np.degrees(np.percentile(np.abs(w.traces["roll_rad"][start:]), 95))),
        "pitch_p95_deg": float(np.degrees(np.percentile(np.abs(w.traces["pitch_rad"][start:]), 95))),
        "fall_response": fall_response(w),
        "reflexes": {"mode": cfg.reflexes, **(w.reflex_counts or {})},
        "actuators": getattr(ROBOTS[cfg.model].actuators, "source", None),
        "cpg_frequency_hz": f_cpg,
        "burst_frequency_hz": net.frequency_hz,
        "step_frequency_hz": (f_cpg / 2.0 / w.time_scale) if f_cpg else None,
        "alternation": net.alternation,
        "rhythm": net.rhythm.to_json() if net.rhythm else None,
        "lockups": w.lockups,
        "time_scale": w.time_scale, "sensor_rate_hz": cfg.sensor_rate_hz,
        "mean_foot_force_n": float(np.mean(w.traces["foot_force_n"][start:])),
        "mean_total_foot_force_n": float(np.mean(w.traces["foot_force_n"][start:].sum(axis=1))),
        "peak_total_foot_force_n": float(np.max(w.traces["foot_force_n"][start:].sum(axis=1))),
        "mean_voltage_v": float(np.mean(w.traces["voltage_v"][start:])),
        "mean_fsr_voltage_v": float(np.mean(w.traces["fsr_voltage_v"][start:])),
        "sensor_conditioning": {"gain": cfg.sensor_gain, "offset_v": cfg.sensor_offset_v},
        "mean_ref_rate_hz": float(np.mean(w.traces["ref_rate_hz"][start:])),
        "gait": gait_correlations(w),
        "gait_quality": quality,
        "loop_wall_s": w.loop_wall_s,
        "real_time_factor": duration / w.loop_wall_s if w.loop_wall_s > 0 else None,
        "video": cfg.video,
    }
    if cfg.realtime:
        out["realtime"] = {"missed_deadlines": w.missed_deadlines, "max_lateness_ms": w.max_lateness_ms,
                           "max_step_compute_ms": w.max_step_compute_ms, "missed_at_s": w.missed_at_s}
    return _json_safe(out)


def _smooth(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving mean over ``n`` samples (shorter at the ends)."""
    if n <= 1 or len(x) < n:
        return x
    kernel = np.ones(n)
    return np.convolve(x, kernel, mode="same") / np.convolve(np.ones_like(x), kernel, mode="same")


def plot_walk(w: Walk, path: str | Path, bursts: dict | None = None) -> Path:
    """Foot forces, sensor voltage, Ref rate, A/B activity, CPG frequency and the velocity along the heading
    against robot time."""

    from scpg.analysis.rates import population_rate
    from scpg.plotting import COLOURS, figure, save_figure

    tr, ts = w.traces, w.time_scale
    t = tr["t_s"]
    fig, ax = figure(6, 1, figsize=(10, 12), sharex=True)
    for i, name in enumerate(w.leg_names):
        ax[0].plot(t, tr["foot_force_n"][:, i], lw=0.6, label=f"{name} ({w.groups[i]})")
    ax[0].set_ylabel("foot force (N)")
    ax[0].legend(ncol=min(6, len(w.leg_names)), fontsize=7, loc="upper right")
    if w.config.sensor_gain != 1.0 or w.config.sensor_offset_v != 0.0:
        ax[1].plot(t, tr["fsr_voltage_v"], color="tab:gray", lw=0.6, label="FSR")
        ax[1].plot(t, tr["voltage_v"], color="tab:purple", lw=0.8,
                   label=f"conditioned ({w.config.sensor_offset_v:g} V + {w.config.sensor_gain:g} x FSR)")
        ax[1].legend(fontsize=7, loc="upper right")
        ax[1].set_ylabel("sensor (V)")
    else:
        ax[1].plot(t, tr["voltage_v"], color="tab:purple", lw=0.8)
        ax[1].set_ylabel("FSR voltage (V)")
    ax[1].set_ylim(-0.1, 5.1)
    ax[2].plot(t, tr["ref_rate_hz"], color=COLOURS["Ref"], lw=0.8)
    ax[2].set_ylabel("Ref rate (Hz)")
    spikes = w.network_result.spikes
    for name in HALF_CENTRE:
        c, r = population_rate(spikes.population(name)[0], spikes.size(name), spikes.duration_ms, 1.0, 5.0)
        ax[3].plot(c * ts / 1000.0, r, color=COLOURS[name], lw=0.7, label=name)
    ax[3].set_ylabel("rate per cell (Hz)")
    ax[3].legend(fontsize=7, loc="upper right")
    # A 2 s window (network time) resolves 0.5 Hz; the default 500 ms would step by 2 Hz.
    freq = time_resolved_frequency(spikes, window_ms=FREQUENCY_WINDOW_MS, step_ms=100.0,
                                   bursts=bursts or population_bursts(spikes))
    ax[4].plot(freq["window_t_ms"] * ts / 1000.0, freq["window_hz"], color="k", lw=1.0)
    ax[4].set_ylabel(f"CPG freq. (Hz, network\ntime, {FREQUENCY_WINDOW_MS / 1000:g} s window)")
    dt = t[1] - t[0] if len(t) > 1 else 1.0
    # along the body's heading, so that a turn or a backward walk reads as what it is (not as its +x part)
    yaw = tr["yaw_rad"]
    v = np.gradient(tr["x_m"], dt) * np.cos(yaw) + np.gradient(tr["y_m"], dt) * np.sin(yaw)
    ax[5].plot(t, _smooth(v, max(1, int(round(0.5 / dt)))), color="tab:green", lw=1.0)
    ax[5].axhline(0, color="k", lw=0.5)
    ax[5].set_ylabel("velocity along heading\n(m/s, 0.5 s mean)")
    ax[5].set_xlabel("robot time (s)")
    mode = "closed loop" if w.config.open_loop_voltage_v is None else f"open loop at {w.config.open_loop_voltage_v:g} V"
    ax[0].set_title(f"{w.config.model}, {mode}, payload {w.config.payload_kg:g} kg, seed {w.config.seed}")
    return save_figure(fig, path)


def write_video(frames: list, path: str | Path, fps: float) -> Path:
    """Frames as MP4 (H.264 through imageio-ffmpeg), or GIF if the suffix says so."""
    import imageio.v2 as imageio

    path = Path(path)
    if path.suffix == ".gif":
        imageio.mimsave(path, frames, duration=1.0 / fps, loop=0)
    else:
        with imageio.get_writer(path, fps=fps, codec="libx264", quality=6, macro_block_size=8) as writer:
            for frame in frames:
                writer.append_data(frame)
    return path


def write_traces(w: Walk, path: str | Path) -> Path:
    """Per-control-step traces as CSV (robot time in s, forces in N, voltage in V, angles in rad)."""
    tr = w.traces
    cols = {k: tr[k] for k in ("t_s", "x_m", "y_m", "z_m", "yaw_rad", "roll_rad", "pitch_rad", "power_w", "voltage_v",
                               "fsr_voltage_v", "ref_rate_hz", "drive_a", "phase_a_rad", "drive_left", "drive_right")}
    for i, name in enumerate(w.leg_names):
        cols[f"force_{name}_n"] = tr["foot_force_n"][:, i]
        cols[f"foot_z_{name}_m"] = tr["foot_xyz_m"][:, i, 2]
        cols[f"hip_{name}_rad"] = tr["hip_q_rad"][:, i]
        cols[f"lift_{name}_rad"] = tr["lift_q_rad"][:, i]
    header = ",".join(cols)
    np.savetxt(path, np.column_stack(list(cols.values())), delimiter=",", header=header, comments="", fmt="%.6g")
    return Path(path)


#: Files of a walk's result (an earlier walk's that this one does not write are removed with it).
WALK_FILES = ("summary.json", "traces.csv", "walk.png", "walk.mp4", "walk.gif", "walk.mcap")


def write_walk(w: Walk, out: str | Path, video_name: str = "walk.mp4", mcap: bool = False) -> dict:
    """Write summary.json, traces.csv, walk.png, (with frames) the video and (``mcap``) walk.mcap into ``out``;
    return the summary."""
    out = Path(out)
    n = len(w.traces["t_s"])
    frame_bytes = sum(f.nbytes for f in w.frames[:1]) * len(w.frames) // 20     # a compressed video, roughly
    check_room(out, n * 40 * 12 * (1 + len(w.leg_names)) + frame_bytes + 2**20)  # traces.csv: ~12 characters a value
    bursts = population_bursts(w.network_result.spikes)
    summary = summarize_walk(w, bursts)
    with staged(out, replaces=WALK_FILES) as tmp:     # the earlier walk stays whole until this one is
        files = {"summary": "summary.json", "traces": write_traces(w, tmp / "traces.csv").name,
                 "plot": plot_walk(w, tmp / "walk.png", bursts).name}
        if w.frames:
            files["video"] = write_video(w.frames, tmp / video_name, w.config.video_fps).name
        if mcap:
            from scpg.robot.mcap_log import write_walk_mcap

            files["mcap"] = write_walk_mcap(w, tmp / "walk.mcap", ROBOTS[w.config.model].joint_names,
                                            list(parse_commands(w.config.commands))).name
        summary["files"] = files
        summary["config"] = _json_safe({k: v for k, v in asdict(w.config).items()})
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary
