"""A walk's figure, video and files: ``walk.png``, ``walk.mp4``/``walk.gif``, ``traces.csv``, ``summary.json`` and
``walk.mcap``, written whole (staged) into one folder by :func:`write_walk`."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import numpy as np

from scpg.analysis.summary import json_safe, population_bursts, time_resolved_frequency
from scpg.model.network import HALF_CENTRE
from scpg.outputs import check_room, staged
from scpg.records import dumps, to_json
from scpg.robot.control.pattern import parse_commands
from scpg.robot.simulation.measures import summarize_walk
from scpg.robot.simulation.run import Walk
from scpg.robot.specs import ROBOTS

#: Sliding window of the plotted CPG frequency, ms of network time.
FREQUENCY_WINDOW_MS = 2000.0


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
    conditioning = w.plan.controller.sensors.conditioning
    if conditioning.gain != 1.0 or conditioning.offset_v != 0.0:
        ax[1].plot(t, tr["fsr_voltage_v"], color="tab:gray", lw=0.6, label="FSR")
        ax[1].plot(t, tr["voltage_v"], color="tab:purple", lw=0.8,
                   label=f"conditioned ({conditioning.offset_v:g} V + {conditioning.gain:g} x FSR)")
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
    fixed_v = w.plan.controller.sensors.open_loop_voltage_v
    mode = "closed loop" if fixed_v is None else f"open loop at {fixed_v:g} V"
    ax[0].set_title(f"{w.plan.body.model}, {mode}, payload {w.plan.body.payload_kg:g} kg, seed {w.plan.seed}")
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
    """Per-control-step traces as CSV (robot time in s, forces in N, voltage in V, angles in rad).

    Each leg's ``hip_<leg>_rad`` and ``lift_<leg>_rad`` (its hip and lift joints, whatever the model calls them),
    then every driven joint measured under its MJCF name, ``<joint>_rad``, as ``/joint_states`` and the summary's
    ``joints`` name it (added where the leg's column has another name: the quadruped's ``knee_LF_rad`` and
    ``abd_LF_rad``; the hexapod's ``hip_L1_rad`` is both)."""
    tr = w.traces
    cols = {k: tr[k] for k in ("t_s", "x_m", "y_m", "z_m", "yaw_rad", "roll_rad", "pitch_rad", "power_w", "voltage_v",
                               "fsr_voltage_v", "ref_rate_hz", "drive_a", "phase_a_rad", "drive_left", "drive_right")}
    for i, name in enumerate(w.leg_names):
        cols[f"force_{name}_n"] = tr["foot_force_n"][:, i]
        cols[f"foot_z_{name}_m"] = tr["foot_xyz_m"][:, i, 2]
        cols[f"hip_{name}_rad"] = tr["hip_q_rad"][:, i]
        cols[f"lift_{name}_rad"] = tr["lift_q_rad"][:, i]
    for j, joint in enumerate(ROBOTS[w.plan.body.model].joint_names):
        cols.setdefault(f"{joint}_rad", tr["q_rad"][:, j])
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
            files["video"] = write_video(w.frames, tmp / video_name, w.plan.camera.fps).name
        joints = ROBOTS[w.plan.body.model].joint_names      # the MJCF's names: /joint_states' and traces.csv's
        if mcap:
            from scpg.robot.mcap_log import write_walk_mcap

            files["mcap"] = write_walk_mcap(w, tmp / "walk.mcap", joints, list(parse_commands(w.plan.schedule))).name
        summary["files"] = files
        summary["joints"] = list(joints)
        # the flags that asked for it where the command line did, else the plan whole
        summary["config"] = json_safe(asdict(w.config) if w.config is not None else to_json(w.plan))
        (tmp / "summary.json").write_text(dumps(summary, indent=2) + "\n")
    return summary
