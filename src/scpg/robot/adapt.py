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
"""

from __future__ import annotations

import csv
import hashlib
import json
from dataclasses import asdict, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from scpg.errors import check_choice
from scpg import __version__
from scpg.experiments.chunks import INLINE, run_chunks
from scpg.robot.config import CONDITIONS, DEFAULT_VALUES, WalkConfig
from scpg.robot.run import summarize_walk, walk
ROW_KEYS = ("condition", "value", "mode", "seed", "mean_total_foot_force_n", "mean_voltage_v", "mean_ref_rate_hz",
            "cpg_frequency_hz", "step_frequency_hz", "alternation", "distance_m", "mean_speed_m_s", "falls",
            "open_loop_voltage_v", "rhythm_healthy", "longest_gap_ms", "tonic")
#: Whole-robot gait quality in every row (:mod:`scpg.robot.gait_quality`); per-leg columns follow them.
QUALITY_KEYS = ("cost_of_transport", "slip_fraction", "stall_time_s", "heading_drift_deg")
#: The closed loop's CPG frequency "follows" the condition when its per-value means span at least this, Hz
#: (two bursts in the network time of a 20 s quadruped walk) with a positive slope on the foot force.
FOLLOWS_MIN_RANGE_HZ = 0.3


def walk_row(task: tuple[WalkConfig, str, float, str]) -> dict:
    """One walk of the study as a table row: ``(config, condition, value, mode)``."""
    cfg, condition, value, mode = task
    s = summarize_walk(walk(cfg))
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

    study = (__version__, asdict(base), condition, tuple(values), tuple(seeds), repr(paper_network()))
    return hashlib.sha256(repr(study).encode()).hexdigest()[:16]


def robot_adapt(out: str | Path, model: str = "quadruped", condition: str = "payload",
                values: Sequence[float] | None = None, seeds: Sequence[int] = (1, 2, 3),
                duration_s: float = 20.0, progress: bool = False, scheduler: str = INLINE,
                workers: int | None = None, sensor_feet: tuple[str, ...] | None = None) -> dict:
    """Run the study (resuming from ``out``) and write its table, figure and report; return the report.

    ``values`` of the condition default to :data:`~scpg.robot.config.DEFAULT_VALUES`.

    ``scheduler``: ``inline`` (default: in this process), ``local`` (an embedded Dask
    LocalCluster of ``workers`` processes) or a Dask scheduler address.
    """
    check_choice("condition", condition, list(CONDITIONS))
    values = DEFAULT_VALUES[condition] if values is None else tuple(values)
    field, unit = CONDITIONS[condition]
    out = Path(out)
    base = WalkConfig(model=model, duration_s=duration_s, sensor_feet=sensor_feet)
    fingerprint = study_fingerprint(base, condition, values, seeds)
    plan = [(v, s) for v in values for s in seeds]

    def tasks(mode: str, **extra) -> list:
        return [(f"{mode}_{field}={v:g}_seed={s}", walk_row,
                 (replace(base, seed=s, **{field: v}, **extra), condition, v, mode)) for v, s in plan]

    rows = run_chunks("robot-adapt", fingerprint, tasks("closed"), out, scheduler, workers, progress)
    nominal = [r["mean_voltage_v"] for r in rows if r["value"] == values[0]]
    v_open = round(float(np.mean(nominal)), 4)
    rows += run_chunks("robot-adapt", fingerprint, tasks("open", open_loop_voltage_v=v_open), out, scheduler,
                       workers, progress)
    with open(out / "adapt.csv", "w", newline="") as fh:
        extra = [k for k in rows[0] if k not in ROW_KEYS]
        w = csv.DictWriter(fh, fieldnames=list(ROW_KEYS) + extra)
        w.writeheader()
        w.writerows(rows)
    report = {"model": model, "condition": condition, "unit": unit, "values": list(values), "seeds": list(seeds),
              "duration_s": duration_s, "sensor_feet": list(sensor_feet) if sensor_feet else "all",
              "open_loop_voltage_v": v_open, "modes": {}}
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
    report["verdict"] = _verdict(report)
    (out / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    (out / "table.md").write_text(_table(report))
    _figure(report, rows, out / "adapt.png")
    return report


def _mean(rows: list[dict], key: str) -> float | None:
    x = [r[key] for r in rows if r.get(key) is not None]
    return float(np.mean(x)) if x else None


def _verdict(report: dict) -> dict:
    """What the study shows: does the closed loop's frequency follow the foot force, and is it faster than open?"""
    closed, open_ = report["modes"]["closed"], report["modes"]["open"]
    f = [p["cpg_frequency_hz"] for p in closed["per_value"]]
    follows = bool(closed["slope_hz_per_n"] is not None and closed["slope_hz_per_n"] > 0
                   and np.nanmax(f) - np.nanmin(f) >= FOLLOWS_MIN_RANGE_HZ)
    faster = [c["mean_speed_m_s"] > o["mean_speed_m_s"] for c, o in zip(closed["per_value"], open_["per_value"])]
    return {"frequency_follows_force": follows, "closed_frequency_range_hz": float(np.nanmax(f) - np.nanmin(f)),
            "closed_faster_at": int(sum(faster)), "values": len(faster)}


def _title(report: dict) -> str:
    v = report["verdict"]
    follows = "follows" if v["frequency_follows_force"] else "does not follow"
    return (f"{report['model']}, {report['condition']}: the closed-loop CPG frequency {follows} the foot force "
            f"(range {v['closed_frequency_range_hz']:.2f} Hz); closed loop faster than open at "
            f"{v['closed_faster_at']} of {v['values']} values")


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
    ax[0].set_xlabel("mean total foot force (N)")
    ax[0].set_ylabel("CPG frequency (Hz, network time)")
    ax[0].legend(fontsize=8)
    unit = f" ({report['unit']})" if report["unit"] else ""
    ax[1].set_xlabel(f"{report['condition']}{unit}")
    ax[1].set_ylabel("mean forward speed (m/s)")
    ax[1].axhline(0, color="k", lw=0.5)
    fig.suptitle(_title(report), fontsize=9)
    save_figure(fig, path)


def _fmt(x, spec: str, scale: float = 1.0) -> str:
    return "n/a" if x is None else format(x * scale, spec)
