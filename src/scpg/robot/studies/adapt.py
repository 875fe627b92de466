"""``scpg robot-adapt``: does the CPG frequency follow what the feet feel?

For each value of one condition (payload on the body in kg, slope in degrees, floor
friction, or the RMS height of a rough floor in m), the robot walks under the
closed-loop sCPG and again under an open-loop sCPG whose Ref input is fixed at the
mean sensor voltage of the closed-loop walk at the first value (the nominal
condition). Same seeds in both modes. Walks run in this process or on Dask
(``scheduler``), and every finished walk is written to ``<out>/chunks/`` at once,
so a killed study resumes where it stopped; ``manifest.json`` refuses a folder
written by another configuration.

Writes adapt.csv (one row per walk), table.md (means and sds per value and mode),
adapt.png (CPG frequency against mean foot force, and walking speed) and
report.json (per mode: the least-squares slope of CPG frequency on foot force, and
the largest change of one seed's frequency across the values, exactly 0 in open loop).

``sensor_gain`` and ``sensor_offset_v`` condition the FSR reading before the Ref mapping
(:class:`~scpg.sensors.fsr.SensorConditioning`). ``open_voltages`` adds a sweep: open-loop walks
with Ref fixed at each of those voltages, at every value and seed, so the report can say which
fixed frequency is best at each value and how the closed loop compares with it
(``report["sweep"]``).

The verdict says where the closed loop *beats* the open loop: faster (walking forward), or a
lower cost of transport, by more than the larger of the two modes' seed-to-seed sds
(:data:`BEATS_MARGIN_SD`) and by at least 5 % (:data:`BEATS_MIN_RELATIVE`).
"""

from __future__ import annotations

import csv
import hashlib
from dataclasses import asdict, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from scpg import __version__
from scpg.errors import check_choice
from scpg.outputs import staged
from scpg.records import dumps
from scpg.robot.compose import with_path
from scpg.robot.config import CONDITION_PATHS, CONDITIONS, DEFAULT_VALUES, WalkConfig
from scpg.robot.simulation.measures import summarize_walk
from scpg.robot.simulation.run import walk
from scpg.sensors.mapping import check_voltage
from scpg.studies import INLINE, StudyContext, one_dict, run_chunks

ROW_KEYS = ("condition", "value", "mode", "seed", "mean_total_foot_force_n", "mean_voltage_v", "mean_ref_rate_hz",
            "cpg_frequency_hz", "step_frequency_hz", "alternation", "distance_m", "mean_speed_m_s", "falls",
            "open_loop_voltage_v", "rhythm_healthy", "longest_gap_ms", "tonic")
#: Whole-robot gait quality in every row (:mod:`scpg.robot.simulation.gait_quality`); per-leg columns follow them.
QUALITY_KEYS = ("cost_of_transport", "slip_fraction", "stall_time_s", "heading_drift_deg")
#: The closed loop's CPG frequency "follows" the condition when its per-value means span at least this, Hz
#: (two bursts in the network time of a 20 s quadruped walk) with a positive slope on the foot force.
FOLLOWS_MIN_RANGE_HZ = 0.3
#: The closed loop beats the open loop on a measure when the difference of the means exceeds this many of
#: the larger of the two seed-to-seed sds (1: the difference is bigger than either mode's own spread) and
#: :data:`BEATS_MIN_RELATIVE` of the open loop's value (so one seed, with no spread, needs 5 %).
BEATS_MARGIN_SD = 1.0
BEATS_MIN_RELATIVE = 0.05


def walk_row(task: tuple) -> dict:
    """One walk of the study as a table row: ``(plan, condition, value, mode[, mcap path])``; with a path,
    the walk is also written there as MCAP (by the process that walks it)."""
    plan, condition, value, mode = task[:4]
    w = walk(plan)
    if len(task) > 4 and task[4]:
        from scpg.robot.control.pattern import parse_commands
        from scpg.robot.mcap_log import write_walk_mcap
        from scpg.robot.specs import robot_spec

        Path(task[4]).parent.mkdir(parents=True, exist_ok=True)
        write_walk_mcap(w, task[4], robot_spec(w.plan.body.model).joint_names,
                        list(parse_commands(w.plan.schedule)))
    s = summarize_walk(w)
    row = {"condition": condition, "value": value, "mode": mode}
    row.update({k: s.get(k) for k in ROW_KEYS if k not in row})
    rhythm = s.get("rhythm") or {}
    row["rhythm_healthy"] = rhythm.get("healthy")
    row["longest_gap_ms"] = rhythm.get("longest_gap_ms")
    row["tonic"] = ",".join(rhythm.get("tonic", [])) or None
    q = s["gait_quality"]
    for key in QUALITY_KEYS:
        row[key] = q.get(key)
    row["lockups"] = len(s.get("lockups") or [])
    legs = q["legs"]
    row["min_duty_factor"] = min((l["duty_factor"] for l in legs.values() if l["duty_factor"] is not None),
                                 default=None)
    row["min_clearance_m"] = min((l["clearance_m"] for l in legs.values() if l["clearance_m"] is not None),
                                 default=None)
    for name, leg in legs.items():
        row[f"duty_{name}"], row[f"clearance_{name}_m"], row[f"slip_{name}_m"] = (
            leg["duty_factor"], leg["clearance_m"], leg["slip_m"])
    return row


def study_fingerprint(base: WalkConfig, condition: str, values, seeds) -> str:
    """What a robot-adapt folder was written by: the walk, the condition, the values, the seeds and the
    network description the controller runs (so a folder made with another preset is refused, not mixed)."""
    from scpg.model.presets import paper_network
    from scpg.robot.simulation.gait_quality import QUALITY_VERSION

    study = (__version__, asdict(base), condition, tuple(values), tuple(seeds), repr(paper_network()),
             QUALITY_VERSION)
    return hashlib.sha256(repr(study).encode()).hexdigest()[:16]


def robot_adapt(out: str | Path, model: str = "quadruped", condition: str = "payload",
                values: Sequence[float] | None = None, seeds: Sequence[int] = (1, 2, 3),
                duration_s: float = 20.0, progress: bool = False, scheduler: str = INLINE,
                workers: int | None = None, sensor_feet: tuple[str, ...] | None = None,
                sensor_gain: float = 1.0, sensor_offset_v: float = 0.0,
                open_voltages: Sequence[float] | None = None, mcap: bool = False) -> dict:
    """Run the study (resuming from ``out``) and write its table, figure and report; return the report.

    ``values`` of the condition default to :data:`~scpg.robot.config.DEFAULT_VALUES`.

    ``mcap``: also each walk computed now as ``<out>/walks/<task>.mcap`` (written where the walk runs: with a
    remote scheduler, on the worker's disk; walks resumed from chunks are not walked again).

    ``scheduler``: ``inline`` (default: in this process), ``local`` (an embedded Dask
    LocalCluster of ``workers`` processes) or a Dask scheduler address.
    """
    check_choice("condition", condition, list(CONDITIONS))
    values = DEFAULT_VALUES[condition] if values is None else tuple(values)
    field, unit = CONDITIONS[condition]
    out = Path(out)
    study = StudyContext(out, scheduler, workers, progress)
    base = WalkConfig(model=model, duration_s=duration_s, sensor_feet=sensor_feet, sensor_gain=sensor_gain,
                      sensor_offset_v=sensor_offset_v)
    for v in open_voltages or ():
        check_voltage(v, "open_voltages")
    sweep = tuple(float(v) for v in (open_voltages or ()))
    fingerprint = study_fingerprint(base, condition, values, seeds)   # a sweep can be added to a finished study
    plan = [(v, s) for v in values for s in seeds]

    def tasks(mode: str, **extra) -> list:
        """Each walk of one mode: the base's plan for the seed, with the condition's path set to the value."""
        keys = [f"{mode}_{field}={v:g}_seed={s}" for v, s in plan]
        return [(key, walk_row, (with_path(replace(base, seed=s, **extra).plan(), CONDITION_PATHS[condition], v),
                                 condition, v, mode)
                 + ((str(out / "walks" / f"{key}.mcap"),) if mcap else ()))
                for key, (v, s) in zip(keys, plan)]

    with study.connected() as ctx:          # one cluster for every batch of walks
        rows = run_chunks("robot-adapt", fingerprint, tasks("closed"), ctx, one_dict)
        nominal = [r["mean_voltage_v"] for r in rows if r["value"] == values[0]]
        v_open = round(float(np.mean(nominal)), 4)
        rows += run_chunks("robot-adapt", fingerprint, tasks("open", open_loop_voltage_v=v_open), ctx, one_dict)
        for v in sweep:
            rows += run_chunks("robot-adapt", fingerprint,
                               [(f"sweep_{k}", fn, (cfg, c, val, "sweep", *rest))
                                for k, fn, (cfg, c, val, _, *rest) in tasks(f"{v:g}V", open_loop_voltage_v=v)],
                               ctx, one_dict)
    report = {"model": model, "condition": condition, "unit": unit, "values": list(values), "seeds": list(seeds),
              "duration_s": duration_s, "sensor_feet": list(sensor_feet) if sensor_feet else "all",
              "open_loop_voltage_v": v_open, "sensor_conditioning": {"gain": sensor_gain, "offset_v": sensor_offset_v},
              "modes": {}}
    for mode in ("closed", "open"):
        sel = [r for r in rows if r["mode"] == mode]
        force = np.array([r["mean_total_foot_force_n"] for r in sel])
        freq = np.array([np.nan if r["cpg_frequency_hz"] is None else r["cpg_frequency_hz"] for r in sel])
        ok = np.isfinite(freq)
        slope = None
        if ok.sum() >= 2 and np.ptp(force[ok]) > 0:
            slope = round(float(np.polyfit(force[ok], freq[ok], 1)[0]), 9) + 0.0   # + 0.0: no "-0"
        per_value = []
        for v in values:
            g = [r for r in sel if r["value"] == v]
            f = np.array([r["cpg_frequency_hz"] or np.nan for r in g], dtype=float)
            per_value.append({"value": v,
                              "foot_force_n": float(np.mean([r["mean_total_foot_force_n"] for r in g])),
                              "voltage_v": float(np.mean([r["mean_voltage_v"] for r in g])),
                              "cpg_frequency_hz": float(np.nanmean(f)), "cpg_frequency_sd_hz": float(np.nanstd(f)),
                              "mean_speed_m_s": float(np.mean([r["mean_speed_m_s"] for r in g])),
                              "mean_speed_sd_m_s": float(np.std([r["mean_speed_m_s"] for r in g])),
                              "cost_of_transport_sd": _sd(g, "cost_of_transport"),
                              "falls": int(sum(r["falls"] for r in g)),
                              "min_duty_factor": _mean(g, "min_duty_factor"),
                              "min_clearance_m": _mean(g, "min_clearance_m"),
                              "cost_of_transport": _mean(g, "cost_of_transport"),
                              "rhythm_healthy_fraction": float(np.mean([bool(r.get("rhythm_healthy")) for r in g]))})
        by_seed = {}
        for r in sel:
            by_seed.setdefault(r["seed"], []).append(np.nan if r["cpg_frequency_hz"] is None else r["cpg_frequency_hz"])
        change = max(float(np.nanmax(f) - np.nanmin(f)) for f in by_seed.values())
        report["modes"][mode] = {"slope_hz_per_n": slope, "max_change_within_seed_hz": change,
                                 "per_value": per_value}
    if sweep:
        report["sweep"] = _sweep(rows, values, sweep, report)
    report["verdict"] = _verdict(report)
    with staged(out) as tmp:    # the earlier tables stay whole until these are written (the chunks are kept)
        with open(tmp / "adapt.csv", "w", newline="") as fh:
            extra = [k for k in rows[0] if k not in ROW_KEYS]
            w = csv.DictWriter(fh, fieldnames=list(ROW_KEYS) + extra)
            w.writeheader()
            w.writerows(rows)
        (tmp / "report.json").write_text(dumps(report, indent=2) + "\n")
        (tmp / "table.md").write_text(_table(report))
        _figure(report, rows, tmp / "adapt.png")
    return report


def _mean(rows: list[dict], key: str) -> float | None:
    x = [r[key] for r in rows if r.get(key) is not None]
    return float(np.mean(x)) if x else None


def _sd(rows: list[dict], key: str) -> float | None:
    x = [r[key] for r in rows if r.get(key) is not None]
    return float(np.std(x)) if x else None


def _sweep(rows: list[dict], values, voltages, report: dict) -> dict:
    """Per value: speed, cost of transport and CPG frequency at each fixed voltage, the best voltage for
    speed, and the closed loop beside it."""
    per_value = []
    for i, v in enumerate(values):
        at = {}
        for volt in voltages:
            g = [r for r in rows if r["mode"] == "sweep" and r["value"] == v and r["open_loop_voltage_v"] == volt]
            at[f"{volt:g}"] = {"mean_speed_m_s": float(np.mean([r["mean_speed_m_s"] for r in g])),
                               "cost_of_transport": _mean(g, "cost_of_transport"),
                               "cpg_frequency_hz": _mean(g, "cpg_frequency_hz")}
        best = max(at, key=lambda k: at[k]["mean_speed_m_s"])
        closed = report["modes"]["closed"]["per_value"][i]
        per_value.append({"value": v, "voltages": at, "fastest_voltage_v": float(best),
                          "fastest_speed_m_s": at[best]["mean_speed_m_s"],
                          "closed_speed_m_s": closed["mean_speed_m_s"],
                          "closed_over_fastest": closed["mean_speed_m_s"] / at[best]["mean_speed_m_s"]
                          if at[best]["mean_speed_m_s"] > 0 else None})
    # the one fixed voltage whose slowest value is fastest: what an open loop could do at best over the range
    worst = {f"{volt:g}": min(p["voltages"][f"{volt:g}"]["mean_speed_m_s"] for p in per_value) for volt in voltages}
    robust = max(worst, key=worst.get)
    return {"voltages": list(voltages), "per_value": per_value,
            "best_single_voltage_v": float(robust), "best_single_voltage_slowest_m_s": worst[robust],
            "closed_slowest_m_s": min(p["closed_speed_m_s"] for p in per_value)}


def _beats(c: float | None, o: float | None, c_sd: float | None, o_sd: float | None, higher_is_better: bool) -> bool:
    if c is None or o is None:
        return False
    margin = max(BEATS_MARGIN_SD * max(c_sd or 0.0, o_sd or 0.0), BEATS_MIN_RELATIVE * abs(o))
    return bool((c - o if higher_is_better else o - c) > margin)


def _verdict(report: dict) -> dict:
    """What the study shows: does the closed loop's frequency follow the foot force, is it faster than open,
    and where does it beat the open loop (speed, cost of transport) by more than the seeds' spread?"""
    closed, open_ = report["modes"]["closed"], report["modes"]["open"]
    f = [p["cpg_frequency_hz"] for p in closed["per_value"]]
    follows = bool(closed["slope_hz_per_n"] is not None and closed["slope_hz_per_n"] > 0
                   and np.nanmax(f) - np.nanmin(f) >= FOLLOWS_MIN_RANGE_HZ)
    pairs = list(zip(closed["per_value"], open_["per_value"]))
    faster = [c["mean_speed_m_s"] > max(o["mean_speed_m_s"], 0.0) for c, o in pairs]   # forward, and faster
    # a closed loop that falls more often than the open loop does not beat it there, however far it gets
    # (a walk's distance adds up the walking before and after each fall)
    falls_more = [c["value"] for c, o in pairs if c.get("falls", 0) > o.get("falls", 0)]
    # on speed only a robot that walks forward (> 0 along +x) can beat: less negative is circling or sliding back
    beats_speed = [c["value"] for c, o in pairs if c["mean_speed_m_s"] > 0 and c["value"] not in falls_more and _beats(
        c["mean_speed_m_s"], o["mean_speed_m_s"], c.get("mean_speed_sd_m_s"), o.get("mean_speed_sd_m_s"), True)]
    beats_cot = [c["value"] for c, o in pairs if c["value"] not in falls_more and _beats(
        c.get("cost_of_transport"), o.get("cost_of_transport"), c.get("cost_of_transport_sd"),
        o.get("cost_of_transport_sd"), False)]
    gain = [c["mean_speed_m_s"] / o["mean_speed_m_s"] - 1.0 for c, o in pairs if o["mean_speed_m_s"] > 0]
    return {"frequency_follows_force": follows, "closed_frequency_range_hz": float(np.nanmax(f) - np.nanmin(f)),
            "closed_frequency_slope_sign": None if closed["slope_hz_per_n"] is None
            else int(np.sign(closed["slope_hz_per_n"])),
            "closed_faster_at": int(sum(faster)), "values": len(faster),
            "closed_beats_open_speed_at": beats_speed, "closed_beats_open_cot_at": beats_cot,
            "largest_speed_gain": float(max(gain)) if gain else None,
            "closed_falls_more_at": falls_more,
            "sensor_helps": bool(beats_speed or beats_cot)}


def _title(report: dict) -> str:
    v = report["verdict"]
    if v["frequency_follows_force"]:
        follows = "follows"
    elif v.get("closed_frequency_slope_sign") == -1 and v["closed_frequency_range_hz"] >= FOLLOWS_MIN_RANGE_HZ:
        follows = "falls with"
    else:
        follows = "does not follow"
    title = (f"{report['model']}, {report['condition']}: the closed-loop CPG frequency {follows} the foot force "
             f"(range {v['closed_frequency_range_hz']:.2f} Hz); closed loop faster than open at "
             f"{v['closed_faster_at']} of {v['values']} values")
    if v.get("sensor_helps"):
        unit = report["unit"]
        speed = ", ".join(f"{x:g}{unit}" for x in v["closed_beats_open_speed_at"]) or "none"
        cot = ", ".join(f"{x:g}{unit}" for x in v["closed_beats_open_cot_at"]) or "none"
        title += f"; it beats the open loop on speed at {speed} and on CoT at {cot}"
    if v.get("closed_falls_more_at"):
        title += "; it falls more often than the open loop at " + ", ".join(
            f"{x:g}{report['unit']}" for x in v["closed_falls_more_at"])
    return title


def _table(report: dict) -> str:
    unit = f" ({report['unit']})" if report["unit"] else ""
    lines = [f"# {report['model']}: CPG frequency under {report['condition']}",
             "",
             f"Seeds {report['seeds']}, {report['duration_s']:g} s of robot time per walk. Open loop: Ref fixed at "
             f"{report['open_loop_voltage_v']:g} V (the closed loop's mean at {report['values'][0]:g}{unit}).",
             "",
             f"| {report['condition']}{unit} | mode | total foot force (N) | sensor (V) | CPG frequency (Hz) "
             "| speed (m/s) | falls | healthy rhythm | duty factor (worst leg) | clearance (worst leg, cm) | CoT |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for i, v in enumerate(report["values"]):
        for mode in ("closed", "open"):
            p = report["modes"][mode]["per_value"][i]
            lines.append(f"| {v:g} | {mode} | {p['foot_force_n']:.2f} | {p['voltage_v']:.2f} | "
                         f"{p['cpg_frequency_hz']:.2f} ± {p['cpg_frequency_sd_hz']:.2f} | "
                         f"{p['mean_speed_m_s']:.3f} | {p['falls']} | "
                         f"{100 * p.get('rhythm_healthy_fraction', float('nan')):.0f} % | "
                         f"{_fmt(p.get('min_duty_factor'), '.2f')} | {_fmt(p.get('min_clearance_m'), '.1f', 100)} | "
                         f"{_fmt(p.get('cost_of_transport'), '.1f')} |")
    lines.append("")
    lines.append(f"**{_title(report)}.**")
    lines.append("")
    g = report.get("sensor_conditioning")
    if g and (g["gain"] != 1.0 or g["offset_v"] != 0.0):
        lines += [f"Sensor conditioning: Ref's voltage = clip({g['offset_v']:g} V + {g['gain']:g} x FSR, 0, 5 V).", ""]
    sw = report.get("sweep")
    if sw:
        volts = [f"{x:g}" for x in sw["voltages"]]
        lines += ["Open-loop sweep, speed (m/s) with Ref fixed at each voltage:", "",
                  f"| {report['condition']}{unit} | " + " | ".join(f"{x} V" for x in volts)
                  + " | fastest | closed loop | closed / fastest |",
                  "|---|" + "---|" * (len(volts) + 3)]
        for p in sw["per_value"]:
            lines.append(f"| {p['value']:g} | " + " | ".join(f"{p['voltages'][x]['mean_speed_m_s']:.3f}" for x in volts)
                         + f" | {p['fastest_voltage_v']:g} V | {p['closed_speed_m_s']:.3f} | "
                         f"{_fmt(p['closed_over_fastest'], '.2f')} |")
        lines += ["", f"- the one fixed voltage with the fastest slowest value: {sw['best_single_voltage_v']:g} V "
                  f"(slowest {sw['best_single_voltage_slowest_m_s']:.3f} m/s); the closed loop's slowest: "
                  f"{sw['closed_slowest_m_s']:.3f} m/s", ""]
    for mode in ("closed", "open"):
        s = report["modes"][mode]["slope_hz_per_n"]
        change = report["modes"][mode]["max_change_within_seed_hz"]
        lines.append(f"- {mode} loop: CPG frequency slope on total foot force "
                     f"{'n/a' if s is None else f'{s:+.4f}'} Hz/N; largest change of one seed's frequency "
                     f"across the values {change:.2f} Hz")
    return "\n".join(lines) + "\n"


def _figure(report: dict, rows: list[dict], path: Path) -> None:

    from scpg.plotting import figure, save_figure

    fig, ax = figure(1, 2, figsize=(11, 4.2))
    styles = {"closed": ("tab:blue", "o", "closed loop (FSR → Ref)"),
              "open": ("tab:gray", "s", f"open loop (Ref at {report['open_loop_voltage_v']:g} V)")}
    for mode, (colour, marker, label) in styles.items():
        sel = [r for r in rows if r["mode"] == mode]
        ax[0].scatter([r["mean_total_foot_force_n"] for r in sel], [r["cpg_frequency_hz"] for r in sel],
                      color=colour, marker=marker, alpha=0.35, s=14)
        pv = report["modes"][mode]["per_value"]
        ax[0].errorbar([p["foot_force_n"] for p in pv], [p["cpg_frequency_hz"] for p in pv],
                       yerr=[p["cpg_frequency_sd_hz"] for p in pv], color=colour, marker=marker, label=label)
        ax[1].plot(report["values"], [p["mean_speed_m_s"] for p in pv], color=colour, marker=marker, label=label)
    sw = report.get("sweep")
    if sw:
        cmap = __import__("matplotlib").colormaps["Greys"]
        for j, volt in enumerate(sw["voltages"]):
            ax[1].plot(report["values"], [p["voltages"][f"{volt:g}"]["mean_speed_m_s"] for p in sw["per_value"]],
                       color=cmap(0.3 + 0.6 * j / max(1, len(sw["voltages"]) - 1)), lw=0.8, ls="--",
                       label=f"open loop at {volt:g} V" if j in (0, len(sw["voltages"]) - 1) else None)
    ax[0].set_xlabel("mean total foot force (N)")
    ax[0].set_ylabel("CPG frequency (Hz, network time)")
    ax[0].legend(fontsize=8)
    unit = f" ({report['unit']})" if report["unit"] else ""
    ax[1].set_xlabel(f"{report['condition']}{unit}")
    ax[1].set_ylabel("mean forward speed (m/s)")
    ax[1].axhline(0, color="k", lw=0.5)
    if sw:
        ax[1].legend(fontsize=7)
    fig.suptitle(_title(report), fontsize=9)
    save_figure(fig, path)


def _fmt(x, spec: str, scale: float = 1.0) -> str:
    return "n/a" if x is None else format(x * scale, spec)
