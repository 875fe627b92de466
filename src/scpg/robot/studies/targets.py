"""The gait targets, checked on many seeds: ``python -m scpg.robot.studies.targets --seeds 31-60``.

A walk *meets the targets* (docs/robots.md, "Gait quality, measured") when, on a flat floor with
the robot's defaults, every leg's duty factor lies in :data:`TARGETS` (``duty_min``..``duty_max``),
every foot lifts at least ``clearance_m`` in swing (the median over its swings), the worst leg's
slip is under ``slip_fraction`` of the distance walked, and the robot neither stalls nor falls.
The gains of :data:`~scpg.robot.specs.ROBOTS` were tuned on seeds 1-15; the report is meant for
seeds the tuning never saw, and gives the fraction of seeds that meet every target and the worst
seed of each measure, not a mean.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from scpg.errors import ConfigError
from scpg.records import dumps
from scpg.robot.control.pattern import GAIT_PATTERNS

#: The targets per robot: duty factor range, clearance (m), slip (fraction of the distance walked).
TARGETS = {
    "quadruped": {"duty_min": 0.5, "duty_max": 0.75, "clearance_m": 0.02, "slip_fraction": 0.10},
    "hexapod": {"duty_min": 0.5, "duty_max": 0.75, "clearance_m": 0.02, "slip_fraction": 0.10},
    "biped": {"duty_min": 0.5, "duty_max": None, "clearance_m": 0.02, "slip_fraction": 0.10},
    "ant": {"duty_min": 0.5, "duty_max": 0.75, "clearance_m": 0.02, "slip_fraction": 0.10},
}


def targets_for(model: str) -> dict:
    """The targets of any registered robot: :data:`TARGETS`' own, or, for a robot of one's own, the project's
    defaults from its spec (a two-legged robot's stance may last more than 0.75 of its cycle, as the biped's)."""
    from scpg.robot.specs import robot_spec

    spec = robot_spec(model)                     # an unknown name lists the registered ones
    if model in TARGETS:
        return TARGETS[model]
    return {"duty_min": 0.5, "duty_max": None if len(spec.legs) <= 2 else 0.75, "clearance_m": 0.02,
            "slip_fraction": 0.10}


#: What an offered gait must do (issue: "every offered gait walks"): every foot lifts this much (m), each leg
#: lifts off within this many cycles of its commanded place in the cycle, and the heading drifts less than this
#: per 10 s (deg).
OFFER = {"clearance_m": 0.02, "contact_order_cycles": 0.05, "drift_deg_per_10_s": 10.0}


def walk_quality(model: str, seed: int, duration_s: float = 10.0, gait: str | None = None,
                 speed: float = 1.0, any_pattern: bool = False, physics_step_ms: float | None = None,
                 integrator: str | None = None) -> dict:
    """One flat-floor walk with the robot's defaults (or ``gait``, ``speed``, and MuJoCo's step and integrator):
    its per-leg extremes, whether it meets the targets (:data:`TARGETS`) and whether it walks the gait as offered
    (:data:`OFFER`); ``real_time_factor`` is its loop's (robot s per wall s).
    ``any_pattern``: also a gait pattern (or speed) the robot does not offer (to show why it does not)."""
    from dataclasses import replace

    from scpg.robot.config import WalkConfig
    from scpg.robot.control.pattern import DRIVE_MAX, gait_pattern
    from scpg.robot.simulation.gait_quality import contact_order
    from scpg.robot.simulation.measures import summarize_walk
    from scpg.robot.simulation.run import walk
    from scpg.robot.specs import REGISTRY, robot_spec

    if any_pattern:
        REGISTRY.add(model, replace(robot_spec(model), gaits=None, max_speed=DRIVE_MAX))
    try:
        w = walk(WalkConfig(model=model, duration_s=duration_s, seed=seed, gait=gait, speed=speed,
                            physics_step_ms=physics_step_ms, integrator=integrator))
    finally:
        if any_pattern:
            REGISTRY.remove(model)
    s = summarize_walk(w)
    q, t = s["gait_quality"], targets_for(model)
    legs = q["legs"].values()
    duty = [leg["duty_factor"] for leg in legs]
    clearance = [leg["clearance_m"] or 0.0 for leg in legs]
    slip = q["slip_fraction"] if q["slip_fraction"] is not None else float("inf")
    checks = {"duty_min": min(duty) >= t["duty_min"],
              "duty_max": t["duty_max"] is None or max(duty) <= t["duty_max"],
              "clearance": min(clearance) >= t["clearance_m"], "slip": slip < t["slip_fraction"],
              "stall": q["stall_time_s"] == 0.0, "falls": s["falls"] == 0}
    start = len(w.traces["t_s"]) // 10
    order = contact_order(w.traces["foot_force_n"][start:], gait_pattern(s["gaits"][0]["gait"]).offsets_of(w.leg_names),
                          float(w.traces["t_s"][0]))
    drift = abs(q["heading_drift_deg"]) * 10.0 / s["duration_s"]
    offer = {"clearance": min(clearance) >= OFFER["clearance_m"],
             "contact_order": order["worst"] is not None and order["worst"] <= OFFER["contact_order_cycles"],
             "drift": drift < OFFER["drift_deg_per_10_s"], "falls": s["falls"] == 0}
    return {"model": model, "seed": seed, "gait": s["gaits"][0]["gait"], "speed": speed, "duty_min": min(duty),
            "duty_max": max(duty), "clearance_min_m": min(clearance), "slip_fraction": slip,
            "stall_time_s": q["stall_time_s"], "falls": s["falls"], "speed_m_s": s["mean_speed_m_s"],
            "cost_of_transport": q["cost_of_transport"], "contact_order_cycles": order["worst"],
            "drift_deg_per_10_s": drift, "checks": checks, "meets_targets": all(checks.values()),
            "offer_checks": offer, "walks_as_offered": all(offer.values()),
            "real_time_factor": s["real_time_factor"]}


def _call(job: tuple) -> dict:
    fn, args = job
    return fn(*args)


def walk_all(name: str, fn, jobs: list[tuple], out: str | Path | None = None, scheduler: str = "local",
             workers: int | None = None, progress: bool = False) -> list[dict]:
    """``fn(*job)`` for every job, in job order, through the study runner (:func:`scpg.studies.run_chunks`): each
    walk a chunk in ``out/chunks`` as it ends, so that a killed study resumes, on ``scheduler`` (``local``: a
    LocalCluster of ``workers`` processes, one walk per core). ``out`` None: a temporary folder (nothing kept).
    The fingerprint holds what a row depends on beyond the jobs: the ``paper`` network and the gait measures'
    version (:data:`~scpg.robot.simulation.gait_quality.QUALITY_VERSION`), so that no row made before either
    changed is read back."""
    import hashlib
    import tempfile

    from scpg import __version__
    from scpg.model import paper_network
    from scpg.robot.simulation.gait_quality import QUALITY_VERSION
    from scpg.studies import StudyContext, one_dict, run_chunks

    fingerprint = hashlib.sha256(repr((__version__, name, jobs, repr(paper_network()), QUALITY_VERSION))
                                 .encode()).hexdigest()[:16]
    tasks = [("_".join(f"{a:g}" if isinstance(a, float) else str(a) for a in job), _call, (fn, job)) for job in jobs]
    if out is not None:
        return run_chunks(name, fingerprint, tasks, StudyContext(Path(out), scheduler, workers, progress), one_dict)
    with tempfile.TemporaryDirectory(prefix=f"scpg_{name}_") as tmp:
        return run_chunks(name, fingerprint, tasks, StudyContext(Path(tmp), scheduler, workers, progress), one_dict)


def check_targets(models, seeds, duration_s: float = 10.0, workers: int | None = None, out: str | Path | None = None,
                  scheduler: str = "local", progress: bool = False) -> dict:
    """Every model on every seed (:func:`walk_all`: resumable from ``out``, on ``scheduler``): per-seed rows and,
    per model, the fraction of seeds that meet the targets and the worst seed of each measure."""
    targets = {m: targets_for(m) for m in models}
    jobs = [(m, s, duration_s) for m in models for s in seeds]
    rows = walk_all("gait-targets", walk_quality, jobs, out, scheduler, workers, progress)
    out = {"seeds": list(seeds), "duration_s": duration_s, "targets": targets, "models": {}}
    for m in models:
        mine = [r for r in rows if r["model"] == m]
        worst = lambda key, pick: pick(mine, key=lambda r: r[key])  # noqa: E731
        out["models"][m] = {
            "fraction_meeting": sum(r["meets_targets"] for r in mine) / len(mine),
            "failed_seeds": [r["seed"] for r in mine if not r["meets_targets"]],
            "worst": {"duty_min": worst("duty_min", min), "duty_max": worst("duty_max", max),
                      "clearance_min_m": worst("clearance_min_m", min), "slip_fraction": worst("slip_fraction", max),
                      "stall_time_s": worst("stall_time_s", max)},
            "rows": mine}
    return out


def check_offer(models, seeds, speeds=(1.0,), duration_s: float = 10.0, workers: int | None = None,
                out: str | Path | None = None, scheduler: str = "local", progress: bool = False) -> dict:
    """Every gait pattern of each robot at ``speeds`` (1.0) and its default gait at the others, on ``seeds``
    (:func:`walk_all`): which walk as offered (:data:`OFFER`), and the worst seed of each measure."""
    from scpg.robot.specs import robot_spec

    jobs = []
    for m in models:
        targets_for(m)
        names = [n for n, p in GAIT_PATTERNS.items() if set(p.offsets) == {leg.name for leg in robot_spec(m).legs}]
        jobs += [(m, s, duration_s, g, 1.0, True) for g in names for s in seeds]
        jobs += [(m, s, duration_s, None, v, True) for v in speeds if v != 1.0 for s in seeds]
    rows = walk_all("gaits-offered", walk_quality, jobs, out, scheduler, workers, progress)
    report = {"seeds": list(seeds), "duration_s": duration_s, "offer": OFFER, "rows": rows, "cases": []}
    for key in dict.fromkeys((r["model"], r["gait"], r["speed"]) for r in rows):
        mine = [r for r in rows if (r["model"], r["gait"], r["speed"]) == key]
        known = [r["contact_order_cycles"] for r in mine if r["contact_order_cycles"] is not None]
        report["cases"].append({"model": key[0], "gait": key[1], "speed": key[2],
                             "offered": key[1] in robot_spec(key[0]).gait_names and abs(key[2]) <= robot_spec(key[0]).max_speed,
                             "fraction_walking_as_offered": sum(r["walks_as_offered"] for r in mine) / len(mine),
                             "fraction_meeting_targets": sum(r["meets_targets"] for r in mine) / len(mine),
                             "clearance_min_m": min(r["clearance_min_m"] for r in mine),
                             "contact_order_worst_cycles": max(known) if len(known) == len(mine) else None,
                             "drift_worst_deg_per_10_s": max(r["drift_deg_per_10_s"] for r in mine),
                             "falls": sum(r["falls"] for r in mine)})
    return report


def offer_markdown(report: dict) -> str:
    """The offer report as a table, one row per robot, gait and speed."""
    o = report["offer"]
    lines = [f"Flat floor, {report['duration_s']:g} s per walk, seeds {report['seeds'][0]}-{report['seeds'][-1]} "
             f"({len(report['seeds'])} seeds the tuning never saw). A gait walks as offered when every foot lifts "
             f">= {100 * o['clearance_m']:g} cm, each leg lifts off within {o['contact_order_cycles']:g} cycle of its "
             f"offset and the heading drifts under {o['drift_deg_per_10_s']:g} deg per 10 s, with no fall. "
             "Worst seed in each cell.", "",
             "| robot | gait | speed | offered | seeds walking as offered | meeting the gait targets | clearance "
             "| contact order (cycle) | drift (deg / 10 s) | falls |", "|---|---|---|---|---|---|---|---|---|---|"]
    for c in report["cases"]:
        order = "n/a" if c["contact_order_worst_cycles"] is None else f"{c['contact_order_worst_cycles']:.3f}"
        lines.append(f"| {c['model']} | {c['gait']} | {c['speed']:g} | {'yes' if c['offered'] else 'no'} "
                     f"| {c['fraction_walking_as_offered']:.0%} | {c['fraction_meeting_targets']:.0%} "
                     f"| {100 * c['clearance_min_m']:.1f} cm | {order} | {c['drift_worst_deg_per_10_s']:.1f} "
                     f"| {c['falls']} |")
    return "\n".join(lines) + "\n"


def markdown(report: dict) -> str:
    """The report as a table: per robot, the fraction of seeds meeting the targets and each measure's worst seed."""
    lines = [f"Flat floor, the robots' defaults, {report['duration_s']:g} s per walk, seeds "
             f"{report['seeds'][0]}-{report['seeds'][-1]} ({len(report['seeds'])} seeds; the gains were tuned "
             "on seeds 1-15). Each cell is the worst seed (seed in brackets).", "",
             "| robot | seeds meeting every target | duty factor, lowest leg | highest leg | clearance, lowest foot "
             "| slip, worst leg | stall | falls |", "|---|---|---|---|---|---|---|---|"]
    for m, r in report["models"].items():
        t, w = report["targets"][m], r["worst"]
        high = f"{w['duty_max']['duty_max']:.3f} ({w['duty_max']['seed']})"
        lines.append(
            f"| {m} | {r['fraction_meeting']:.0%} | {w['duty_min']['duty_min']:.3f} ({w['duty_min']['seed']}) "
            f"| {high}{'' if t['duty_max'] else ' (no upper target)'} "
            f"| {100 * w['clearance_min_m']['clearance_min_m']:.1f} cm ({w['clearance_min_m']['seed']}) "
            f"| {100 * w['slip_fraction']['slip_fraction']:.1f} % ({w['slip_fraction']['seed']}) "
            f"| {w['stall_time_s']['stall_time_s']:.2f} s | {sum(x['falls'] for x in r['rows'])} |")
    lines += ["", "Targets: duty factor " + "; ".join(
        f"{m} {t['duty_min']}-{t['duty_max'] or 'any'}" for m, t in report["targets"].items())
        + ", every foot >= 2 cm, slip < 10 % of the distance, no stall, no fall."]
    return "\n".join(lines) + "\n"


def _seeds(text: str) -> list[int]:
    lo, sep, hi = text.partition("-")
    try:
        seeds = list(range(int(lo), int(hi) + 1)) if sep else [int(s) for s in text.split(",")]
    except ValueError:
        raise ConfigError(f"seeds = {text!r} is not a range A-B or a list A,B,...") from None
    if not seeds or min(seeds) < 0:
        raise ConfigError(f"seeds = {text!r}: allowed: non-negative seeds, at least one")
    return seeds


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m scpg.robot.studies.targets", description=__doc__.splitlines()[0])
    p.add_argument("--models", default="quadruped,hexapod,biped,ant")
    p.add_argument("--seeds", default="31-60", help="A-B or A,B,... (default 31-60: seeds the tuning never saw)")
    p.add_argument("--duration-s", type=float, default=10.0)
    add_study_flags(p)
    p.add_argument("--offer", action="store_true",
                   help="every gait pattern of each robot, and its default gait at --speeds: which walk as offered")
    p.add_argument("--speeds", default="0.5,1,1.25,1.5", help="with --offer: comma-separated speeds")
    a = p.parse_args(argv)
    if a.offer:
        models = [m for m in a.models.split(",") if m != "ant"]
        report = check_offer(models, _seeds(a.seeds), tuple(float(v) for v in a.speeds.split(",")), a.duration_s,
                             a.workers, a.out, a.scheduler, a.progress)
        print_and_save(report, offer_markdown(report), a.out)
        return 0
    report = check_targets(a.models.split(","), _seeds(a.seeds), a.duration_s, a.workers, a.out, a.scheduler,
                           a.progress)
    print_and_save(report, markdown(report), a.out)
    return 0


def add_study_flags(p: argparse.ArgumentParser) -> None:
    """``--out`` (the report and the walks' chunks, for resuming), ``--scheduler``, ``--workers``, ``--no-progress``."""
    from scpg.studies import LOCAL

    p.add_argument("--out", default=None, help="folder for report.json, table.md and the walks' chunks (a killed "
                   "study resumes from them); default: nothing kept but the printed table")
    p.add_argument("--scheduler", default=LOCAL,
                   help="'local' (an embedded Dask LocalCluster, one walk per core; default), 'inline' or an address")
    p.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: min(2, CPUs))")
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")


def print_and_save(report: dict, table: str, out: str | None) -> None:
    """Print a study's table; with ``out``, write ``report.json`` and ``table.md`` there (each atomically)."""

    from scpg.outputs import write_atomic

    print(table, end="")
    if out:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        write_atomic(out / "report.json", dumps(report, indent=1) + "\n")
        write_atomic(out / "table.md", table)


if __name__ == "__main__":
    raise SystemExit(main())
