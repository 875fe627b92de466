"""``scpg robot-feedback``: does feedback make the robot robust, measured against the best open loop?

For one robot, over a set of conditions (:func:`conditions`: flat floor; payloads of 1 and 2 body
masses; 1 and 2 cm RMS rough floors; +-10 deg slopes), four controllers walk on seeds the tuning
never saw:

* ``best_fixed``: the sCPG with Ref fixed at the one voltage that is best over the whole set;
* ``oracle``: Ref fixed at the voltage that is best for each condition (a controller that knows it);
* ``closed``: the paper's closed loop (the feet's mean FSR reading drives Ref), no reflexes;
* ``reflexes``: the closed loop with the per-leg rules of ``--reflexes full``
  (:mod:`scpg.robot.control.reflexes`).

The voltages are chosen on the *tuning* seeds: every condition at every voltage of ``voltages``,
open loop, ranked by :func:`rank` (fewest falls, then fastest along the heading). The evaluation
seeds are disjoint from them. Every walk is written to ``<out>/chunks/`` as it finishes, so a
killed study resumes; ``manifest.json`` refuses a folder written by another configuration.

Speed, cost of transport and slip are measured along the path walked (``distance_along_heading_m``,
``path_cost_of_transport``, ``path_slip_fraction``: a walk that veers off +x is not scored as a crawl).
The verdict compares each controller with ``best_fixed`` per condition (and the reflexes with ``closed``): a condition where it falls
more often is a *loss*, whatever its speed (a speed between falls is no win); with no more falls it
*wins* on falls (at most :data:`FALLS_WIN` of them), on cost of transport (lower by more than :data:`COT_MARGIN` of it) or on speed
(faster along its heading by more than :data:`SPEED_MARGIN`), and in both by more than the larger of the
two controllers' seed-to-seed sds. Writes feedback.csv (one row per walk),
report.json, table.md and feedback.png.
"""

from __future__ import annotations

import csv
import hashlib
from dataclasses import asdict, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from scpg import __version__
from scpg.outputs import staged
from scpg.records import dumps
from scpg.robot.config import WalkConfig
from scpg.sensors.mapping import check_voltage
from scpg.studies import INLINE, StudyContext, one_dict, run_chunks

#: The controllers compared, in the table's order.
MODES = ("best_fixed", "oracle", "closed", "reflexes")
#: Fewer falls win when they are at most this fraction of the comparison's (a loss needs only one fall more).
FALLS_WIN = 0.8
#: A lower cost of transport wins when it is lower by more than this fraction of the comparison's.
COT_MARGIN = 0.05
#: A speed wins when it is faster by more than this fraction of the comparison's.
SPEED_MARGIN = 0.05
#: The default fixed voltages tried (V).
VOLTAGES = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0)
#: What a row of feedback.csv holds (the per-walk measures first).
ROW_KEYS = ("condition", "mode", "seed", "open_loop_voltage_v", "falls", "distance_along_heading_m",
            "path_speed_m_s", "mean_speed_m_s", "cost_of_transport", "slip_fraction", "min_clearance_m",
            "min_duty_factor", "cpg_frequency_hz", "mean_voltage_v", "hold_steps", "stumbles", "recovered_falls")


def body_mass_kg(model: str) -> float:
    """The robot's own mass (kg), what the payloads are measured in."""
    from scpg.robot.simulation.models import make_base_env

    env = make_base_env(model)
    try:
        return float(env.unwrapped.scpg_unloaded_mass_kg)
    finally:
        env.close()


def conditions(model: str) -> dict[str, dict]:
    """The conditions by name, each the :class:`~scpg.robot.config.WalkConfig` fields it sets."""
    m = body_mass_kg(model)
    return {"flat": {}, "payload 1x": {"payload_kg": round(m, 3)}, "payload 2x": {"payload_kg": round(2 * m, 3)},
            "rough 1 cm": {"roughness_m": 0.01}, "rough 2 cm": {"roughness_m": 0.02},
            "slope +10": {"slope_deg": 10.0}, "slope -10": {"slope_deg": -10.0}}


def feedback_row(task: tuple) -> dict:
    """One walk as a row: ``(config, condition, mode)``."""
    from scpg.robot.simulation.measures import summarize_walk
    from scpg.robot.simulation.run import walk

    cfg, condition, mode = task
    s = summarize_walk(walk(cfg))
    q = s["gait_quality"]
    legs = q["legs"].values()
    reflexes = s.get("reflexes") or {}
    return {"condition": condition, "mode": mode, "seed": cfg.seed, "open_loop_voltage_v": cfg.open_loop_voltage_v,
            "falls": s["falls"], "distance_along_heading_m": s["distance_along_heading_m"],
            "path_speed_m_s": s["path_speed_m_s"], "mean_speed_m_s": s["mean_speed_m_s"],
            "cost_of_transport": s["path_cost_of_transport"], "slip_fraction": s["path_slip_fraction"],
            "min_clearance_m": min((l["clearance_m"] for l in legs if l["clearance_m"] is not None), default=None),
            "min_duty_factor": min((l["duty_factor"] for l in legs if l["duty_factor"] is not None), default=None),
            "cpg_frequency_hz": s["cpg_frequency_hz"], "mean_voltage_v": s["mean_voltage_v"],
            "hold_steps": reflexes.get("hold_steps"), "stumbles": reflexes.get("stumbles"),
            "recovered_falls": (s.get("fall_response") or {}).get("recovered")}


def rank(rows: list[dict]) -> tuple[int, float]:
    """How good some walks are, larger is better: ``(-falls, speed along the heading)``."""
    return -int(sum(r["falls"] for r in rows)), float(np.mean([r["distance_along_heading_m"] for r in rows]))


def study_fingerprint(base: WalkConfig, names, voltages, tune_seeds, seeds) -> str:
    from scpg.model.presets import paper_network
    from scpg.robot.simulation.gait_quality import QUALITY_VERSION

    study = (__version__, asdict(base), tuple(names), tuple(voltages), tuple(tune_seeds), tuple(seeds),
             repr(paper_network()), QUALITY_VERSION)
    return hashlib.sha256(repr(study).encode()).hexdigest()[:16]


def robot_feedback(out: str | Path, model: str = "quadruped", seeds: Sequence[int] = (21, 22, 23),
                   tune_seeds: Sequence[int] = (1, 2), voltages: Sequence[float] = VOLTAGES,
                   duration_s: float = 20.0, names: Sequence[str] | None = None, progress: bool = False,
                   scheduler: str = INLINE, workers: int | None = None) -> dict:
    """Run the study (resuming from ``out``), write its table, figure and report; return the report.

    ``names``: the conditions of :func:`conditions` to run (default all). ``seeds`` must not meet
    ``tune_seeds``: the fixed voltages are chosen on the latter.
    """
    from scpg.errors import ConfigError, check_choice

    if set(seeds) & set(tune_seeds):
        raise ConfigError(f"seeds = {sorted(set(seeds) & set(tune_seeds))} are also tuning seeds; allowed: "
                          "evaluation seeds the tuning never saw")
    for v in voltages:
        check_voltage(v, "voltages")
    table = conditions(model)
    names = tuple(table) if names is None else tuple(names)
    for n in names:
        check_choice("condition", n, list(table))
    out = Path(out)
    study = StudyContext(out, scheduler, workers, progress)
    base = WalkConfig(model=model, duration_s=duration_s)
    fingerprint = study_fingerprint(base, names, voltages, tune_seeds, seeds)

    def walks(mode: str, seeds_, **fields) -> list:
        return [(f"{mode}_{n}_seed={s}".replace(" ", "_"), feedback_row,
                 (replace(base, seed=s, **table[n], **fields.get(n, {})), n, mode)) for n in names for s in seeds_]

    with study.connected() as ctx:
        tuning = []
        for v in voltages:
            tuning += run_chunks("robot-feedback", fingerprint,
                                 walks(f"tune_{v:g}V", tune_seeds, **{n: {"open_loop_voltage_v": v} for n in names}),
                                 ctx, one_dict)
        for r in tuning:
            r["duration_s"] = duration_s
        at = {(n, v): [r for r in tuning if r["condition"] == n and r["open_loop_voltage_v"] == v]
              for n in names for v in voltages}
        oracle = {n: max(voltages, key=lambda v: rank(at[n, v])) for n in names}
        best = max(voltages, key=lambda v: (sum(rank(at[n, v])[0] for n in names),
                                            sum(rank(at[n, v])[1] for n in names)))
        rows = run_chunks("robot-feedback", fingerprint,
                          walks("best_fixed", seeds, **{n: {"open_loop_voltage_v": best} for n in names}), ctx, one_dict)
        rows += run_chunks("robot-feedback", fingerprint,
                           walks("oracle", seeds, **{n: {"open_loop_voltage_v": oracle[n]} for n in names}),
                           ctx, one_dict)
        rows += run_chunks("robot-feedback", fingerprint, walks("closed", seeds), ctx, one_dict)
        rows += run_chunks("robot-feedback", fingerprint,
                           walks("reflexes", seeds, **{n: {"reflexes": "full"} for n in names}), ctx, one_dict)
    for r in rows:
        r["duration_s"] = duration_s
    report = _report(model, names, table, rows, voltages, best, oracle, seeds, tune_seeds, duration_s)
    with staged(out) as tmp:      # the earlier tables stay whole until these are written (the chunks are kept)
        with open(tmp / "feedback.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(ROW_KEYS), extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
        (tmp / "report.json").write_text(dumps(report, indent=2) + "\n")
        (tmp / "table.md").write_text(_table(report))
        _figure(report, tmp / "feedback.png")
    return report


def _summary(rows: list[dict]) -> dict:
    cot = [r["cost_of_transport"] for r in rows if r["cost_of_transport"] is not None]
    speeds = [r["distance_along_heading_m"] / r["duration_s"] for r in rows]
    falls = [r["falls"] for r in rows]
    return {"falls": int(sum(falls)), "worst_seed_falls": int(max(falls)), "speed_m_s": float(np.mean(speeds)),
            "speed_sd_m_s": float(np.std(speeds)), "slowest_seed_speed_m_s": float(min(speeds)),
            "cost_of_transport": float(np.mean(cot)) if cot else None,
            "cost_of_transport_sd": float(np.std(cot)) if cot else None,
            "slip_fraction": float(np.mean([r["slip_fraction"] for r in rows if r["slip_fraction"] is not None]
                                           or [np.nan])),
            "walks": len(rows)}


def compare(mode: dict, baseline: dict) -> dict:
    """One controller against the baseline in one condition (see the module docstring): loss, or its wins."""
    if mode["falls"] > baseline["falls"]:
        return {"loss": True, "wins": []}
    wins = []
    if mode["falls"] <= FALLS_WIN * baseline["falls"] and mode["falls"] < baseline["falls"]:
        wins.append("falls")
    c, b = mode["cost_of_transport"], baseline["cost_of_transport"]
    spread = max(mode.get("cost_of_transport_sd") or 0.0, baseline.get("cost_of_transport_sd") or 0.0)
    if c is not None and b is not None and b - c > max(COT_MARGIN * abs(b), spread):
        wins.append("cost_of_transport")
    spread = max(mode.get("speed_sd_m_s", 0.0), baseline.get("speed_sd_m_s", 0.0))
    if mode["speed_m_s"] > 0 and mode["speed_m_s"] - baseline["speed_m_s"] > max(
            SPEED_MARGIN * abs(baseline["speed_m_s"]), spread):
        wins.append("speed")
    return {"loss": False, "wins": wins}


def _report(model, names, table, rows, voltages, best, oracle, seeds, tune_seeds, duration_s) -> dict:
    per = {}
    for n in names:
        per[n] = {"fields": table[n], "oracle_voltage_v": oracle[n],
                  "modes": {m: _summary([r for r in rows if r["condition"] == n and r["mode"] == m]) for m in MODES}}
        for m in ("oracle", "closed", "reflexes"):
            per[n]["modes"][m]["against_best_fixed"] = compare(per[n]["modes"][m], per[n]["modes"]["best_fixed"])
        per[n]["modes"]["reflexes"]["against_closed"] = compare(per[n]["modes"]["reflexes"], per[n]["modes"]["closed"])
    verdict = {}
    for m in ("oracle", "closed", "reflexes"):
        verdict[m] = {"wins_at": {n: per[n]["modes"][m]["against_best_fixed"]["wins"] for n in names
                                  if per[n]["modes"][m]["against_best_fixed"]["wins"]},
                      "losses_at": [n for n in names if per[n]["modes"][m]["against_best_fixed"]["loss"]],
                      "falls": int(sum(per[n]["modes"][m]["falls"] for n in names))}
    verdict["best_fixed"] = {"falls": int(sum(per[n]["modes"]["best_fixed"]["falls"] for n in names))}
    verdict["reflexes_against_closed"] = {
        "wins_at": {n: per[n]["modes"]["reflexes"]["against_closed"]["wins"] for n in names
                    if per[n]["modes"]["reflexes"]["against_closed"]["wins"]},
        "losses_at": [n for n in names if per[n]["modes"]["reflexes"]["against_closed"]["loss"]]}
    targets = {n: per[n]["modes"]["reflexes"]["falls"] == 0 for n in ("payload 2x", "rough 2 cm") if n in per}
    return {"model": model, "conditions": list(names), "seeds": list(seeds), "tuning_seeds": list(tune_seeds),
            "duration_s": duration_s, "voltages": list(voltages), "best_fixed_voltage_v": best,
            "per_condition": per, "verdict": verdict, "reflexes_no_fall_at": targets}


def _table(report: dict) -> str:
    lines = [f"# {report['model']}: feedback against the best open loop",
             "",
             f"Evaluation seeds {report['seeds']} (the voltages were chosen on {report['tuning_seeds']}), "
             f"{report['duration_s']:g} s of robot time per walk. best_fixed: Ref at {report['best_fixed_voltage_v']:g} V "
             "in every condition; oracle: the best voltage per condition; closed: the paper's closed loop; "
             "reflexes: the closed loop with --reflexes full.",
             "",
             "| condition | controller | V | falls (worst seed) | speed along heading (m/s, slowest seed) "
             "| CoT (path) | slip (path) | against best_fixed |",
             "|---|---|---|---|---|---|---|---|"]
    for n, c in report["per_condition"].items():
        for m in MODES:
            p = c["modes"][m]
            volts = {"best_fixed": f"{report['best_fixed_voltage_v']:g}", "oracle": f"{c['oracle_voltage_v']:g}"}.get(m, "FSR")
            cmp = p.get("against_best_fixed")
            verdict = "" if cmp is None else ("**loss** (more falls)" if cmp["loss"] else
                                               (", ".join(cmp["wins"]) or "no better"))
            lines.append(f"| {n} | {m} | {volts} | {p['falls']} ({p['worst_seed_falls']}) | "
                         f"{p['speed_m_s']:.3f} ({p['slowest_seed_speed_m_s']:.3f}) | "
                         f"{_fmt(p['cost_of_transport'])} | {_fmt(p['slip_fraction'])} | {verdict} |")
    v = report["verdict"]
    lines += [""]
    for m in ("closed", "reflexes", "oracle"):
        wins = "; ".join(f"{n}: {', '.join(w)}" for n, w in v[m]["wins_at"].items()) or "none"
        losses = ", ".join(v[m]["losses_at"]) or "none"
        lines.append(f"- {m}: {v[m]['falls']} falls in all (best_fixed {v['best_fixed']['falls']}); wins over "
                     f"best_fixed at {wins}; losses at {losses}")
    rc = v["reflexes_against_closed"]
    lines.append("- reflexes against the paper's closed loop: wins at "
                 + ("; ".join(f"{n}: {', '.join(w)}" for n, w in rc["wins_at"].items()) or "none")
                 + "; losses at " + (", ".join(rc["losses_at"]) or "none"))
    for n, ok in report["reflexes_no_fall_at"].items():
        lines.append(f"- with reflexes, {n}: {'no fall' if ok else 'falls remain'}")
    return "\n".join(lines) + "\n"


def _figure(report: dict, path: Path) -> None:
    from scpg.plotting import figure, save_figure

    names = report["conditions"]
    fig, ax = figure(1, 2, figsize=(12, 4.2))
    width = 0.8 / len(MODES)
    x = np.arange(len(names))
    colours = {"best_fixed": "tab:gray", "oracle": "silver", "closed": "tab:blue", "reflexes": "tab:green"}
    for j, m in enumerate(MODES):
        pv = [report["per_condition"][n]["modes"][m] for n in names]
        ax[0].bar(x + j * width, [p["falls"] for p in pv], width, color=colours[m], label=m)
        ax[1].bar(x + j * width, [p["cost_of_transport"] or 0.0 for p in pv], width, color=colours[m], label=m)
    for a, label in zip(ax, ("falls (all seeds)", "cost of transport")):
        a.set_xticks(x + 0.4 - width / 2, names, rotation=30, fontsize=8)
        a.set_ylabel(label)
    ax[0].legend(fontsize=8)
    fig.suptitle(f"{report['model']}: feedback against the best fixed voltage ({report['best_fixed_voltage_v']:g} V)",
                 fontsize=9)
    save_figure(fig, path)


def _fmt(x) -> str:
    return "n/a" if x is None or x != x else f"{x:.2f}"
