"""``scpg robot-adaptation``: does adaptation pay on a course, measured against the best open loop?

One robot walks one course (``--course``, :data:`~scpg.robot.compose.COURSES`: a floor that changes along the
path under a load that changes in time) with eight contenders (:data:`CONTENDERS`):

* ``best_fixed``: Ref fixed at the one voltage of ``voltages`` (default 0-5 V in 0.5 V steps) best on the course
  over the tuning seeds, by the verdict's own rule (:func:`best_of`: the voltage that wins most pairwise verdicts
  against the others, ties to the faster);
* ``oracle``: a voltage per segment, the best of the same tuning walks' per-segment measures (same rule), walked as a
  schedule that knows the course: the voltage switches when the body's furthest x so far enters a segment (the
  split :func:`~scpg.robot.simulation.measures.course_summary` measures segments by). ``scpg robot`` has no flag
  that switches the open-loop voltage during a walk, so this walk is :func:`segment_walk` (its command is
  ``python -m scpg.robot.studies.adaptation --segment-voltages ...``, which takes every ``scpg robot`` flag);
* ``closed``: the paper's closed loop with its default conditioning (gain 1, offset 0 V);
* ``closed_tuned``: the closed loop with the conditioning (``--sensor-gain`` in [-4, 4], its sign included, and
  ``--sensor-offset-v`` in [-5, 5] V) found on the tuning seeds by a seeded CMA-ES (``cma``, from gain 1, offset 0,
  sigma 1, population :data:`CMA_POPSIZE`, at most ``cma_budget`` candidates: a small budget), scored by
  :func:`tuning_score` (the falls per seed, then CoT and speed against ``best_fixed``'s on the same seeds);
* ``reflexes``: Ref fixed, with ``--reflexes full``, at the voltage best on the course with them (tuned as hard as
  ``best_fixed``: every voltage on every tuning seed);
* ``closed_reflexes``: the closed loop with ``--reflexes full``;
* ``spiking_legs``: Ref fixed, with ``--feedback spiking-legs`` (each leg's FSR and a stumble detector of spikes
  inside the network, :mod:`scpg.model.leg_feedback`), at the voltage best on the course with it (tuned as hard as
  ``best_fixed``); judged against ``best_fixed``, the fixed rhythm without it;
* ``spiking_load``: the same with ``--feedback spiking-load`` (the spiking legs and the body's load population,
  which straightens the legs under a payload).

**The same-voltage control.** ``reflexes``, ``spiking_legs`` and ``spiking_load`` run Ref at a fixed voltage of their own, tuned with
their leg feedback; ``verdict_vs_same_voltage`` judges each against the fixed rhythm alone *at that voltage* on the
evaluation seeds (walked for it when it is not ``best_fixed``'s), so that what the voltage's choice brings is not
counted as the feedback's ("n/a" for the contenders without one fixed voltage).

**Falls** (:func:`incidents`) are what the walk counts as a fall by any rule, each once: the reset rule's ``falls``
(which, on a planar robot, are its ``sags``: counted there, not again), the ground rule's falls that the reset rule
missed (``falls_detail.ground_rule.events`` with ``reset`` false) and the ``jams``.

**The verdict** (:func:`verdict`) of a contender against a baseline (``best_fixed``; a contender with reflexes also
against ``reflexes``, ``verdict_vs_matched``): falls first: it *wins* with at most :data:`FALLS_WIN` of the
baseline's falls (and fewer), it *loses* when the baseline has at most that fraction of its; otherwise it wins
with a lower path cost of transport at >= :data:`SPEED_KEEP` of the baseline's path speed, or a higher path speed at
<= :data:`COT_KEEP` of its cost of transport, and loses when the baseline does so against it (both: a tie). A
difference counts only where it exceeds the seeds' spread: the larger of the two contenders' sds over the
evaluation seeds (falls per seed, speed, CoT). Otherwise ``tie``.

Every walk is a chunk in ``<out>/chunks/`` (:func:`scpg.studies.run_chunks`), so a killed study resumes; the
CMA-ES is seeded and asks again for the same candidates, whose walks are then read back. Writes verdict.csv,
verdict.md, report.json and adaptation.png.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import shlex
import sys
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

#: The contenders, in the table's order.
CONTENDERS = ("best_fixed", "oracle", "closed", "closed_tuned", "reflexes", "closed_reflexes", "spiking_legs",
              "spiking_load")
#: The contenders with a leg feedback in spikes, and its ``--feedback`` value.
SPIKING = {"spiking_legs": "spiking-legs", "spiking_load": "spiking-load"}
#: The contenders with reflexes, judged also against ``reflexes``.
WITH_REFLEXES = ("reflexes", "closed_reflexes")
#: A win on falls needs at most this fraction of the baseline's falls.
FALLS_WIN = 0.8
#: A win on cost of transport needs at least this fraction of the baseline's path speed.
SPEED_KEEP = 0.95
#: A win on speed needs at most this multiple of the baseline's path cost of transport.
COT_KEEP = 1.05
#: The fixed voltages tried (V): 0-5 V in 0.5 V steps.
VOLTAGES = tuple(i * 0.5 for i in range(11))
#: CMA-ES population per generation, and the default budget (candidates in all).
CMA_POPSIZE = 4
CMA_BUDGET = 12
#: The conditioning's search box: gain (its sign included) and offset (V).
GAIN_BOUNDS = (-4.0, 4.0)
OFFSET_BOUNDS_V = (-5.0, 5.0)
#: What walks the oracle (its command's program).
SEGMENT_WALK = "python -m scpg.robot.studies.adaptation"


# --- one walk ------------------------------------------------------------------------------------------------

def parse_segment_voltages(text: str) -> dict[str, float]:
    """``"start=5,rough=0.5,..."`` as ``{segment: V}``, each voltage checked."""
    from scpg.errors import ConfigError

    out = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        name, sep, value = item.partition("=")
        if not sep:
            raise ConfigError(f"segment_voltages entry = {item!r} has no '='; allowed: e.g. rough=2.5")
        try:
            v = float(value)
        except ValueError:
            raise ConfigError(f"segment_voltages {name.strip()} = {value!r} is not a number (V)") from None
        check_voltage(v, f"segment_voltages {name.strip()}")
        out[name.strip()] = v
    return out


def format_segment_voltages(volts: dict[str, float]) -> str:
    return ",".join(f"{n}={v:g}" for n, v in volts.items())


@contextlib.contextmanager
def _segment_schedule(cfg: WalkConfig, volts: dict[str, float]):
    """While open: walks of :func:`scpg.robot.simulation.run.walk` drive Ref at ``volts[segment]``, the segment the
    body's furthest x so far (>= 0) lies in, set before every control step."""
    from scpg.errors import ConfigError
    from scpg.robot import compose
    from scpg.robot.simulation import run

    if cfg.course is None or cfg.open_loop_voltage_v is None:
        raise ConfigError("segment voltages need a course (--course) and an open loop (--open-loop-voltage)")
    layout = compose.course_layout(cfg.course, cfg.model)
    names = [s["name"] for s in layout.segments]
    unknown = set(volts) - set(names)
    if unknown:
        raise ConfigError(f"segment_voltages names {sorted(unknown)}; allowed: {', '.join(names)}")
    table = [volts.get(n, cfg.open_loop_voltage_v) for n in names]
    make = run.make_robot_env

    def scheduled(*args, **kwargs):
        env = make(*args, **kwargs)
        ctrl, advance, furthest = env.controller, env.advance, [0.0]

        def step(action=None):
            furthest[0] = max(furthest[0], float(env.body_position()[0]))
            v = table[int(layout.segment_index(furthest[0]))]
            if v != ctrl.voltage_v:
                ctrl.voltage_v = v
                ctrl._rate_hz = float(ctrl.mapping.rate_hz(v))
            return advance(action)

        env.advance = step
        return env

    run.make_robot_env = scheduled
    try:
        yield
    finally:
        run.make_robot_env = make


def segment_walk(cfg: WalkConfig, volts: dict[str, float] | None = None):
    """One walk of ``cfg`` (:func:`~scpg.robot.simulation.run.walk`), with ``volts`` per segment if given."""
    from scpg.robot.simulation.run import walk

    if not volts:
        return walk(cfg)
    with _segment_schedule(cfg, volts):
        return walk(cfg)


def incidents(s: dict) -> dict:
    """A walk summary's falls by every rule, each once (the module docstring): their parts and ``falls``."""
    missed = sum(not e.get("reset") for e in s["falls_detail"]["ground_rule"]["events"])
    jams = len(s.get("jams") or [])
    return {"falls": int(s["falls"]) + missed + jams, "falls_reset": int(s["falls"]), "ground_falls": s["ground_falls"],
            "ground_falls_missed": missed, "sags": s.get("sags"), "jams": jams}


def walk_row(task: tuple) -> dict:
    """One walk as a row: ``(config, segment voltages or None, contender)``."""
    from scpg.robot.simulation.measures import summarize_walk

    cfg, volts, contender = task
    s = summarize_walk(segment_walk(cfg, volts))
    d = s["falls_detail"]
    falls_at = [t for t in d["reset_rule"]["t_s"]] + [e["t_s"] for e in d["ground_rule"]["events"] if not e["reset"]]
    falls_at += [j["t_s"] for j in s.get("jams") or []]
    segments = []
    for seg in s["course"]["segments"]:
        row = {"name": seg["name"], "reached": seg["reached"]}
        if seg["reached"]:
            row.update({k: seg[k] for k in ("t_in_s", "t_out_s", "time_s", "path_speed_m_s",
                                            "path_cost_of_transport", "cpg_frequency_hz")})
            row["falls"] = sum(seg["t_in_s"] <= t < seg["t_out_s"] for t in falls_at)
        segments.append(row)
    return {"contender": contender, "seed": cfg.seed, "open_loop_voltage_v": cfg.open_loop_voltage_v,
            "segment_voltages": volts, "sensor_gain": cfg.sensor_gain, "sensor_offset_v": cfg.sensor_offset_v,
            "reflexes": cfg.reflexes, "feedback": cfg.feedback, **incidents(s), "path_speed_m_s": s["path_speed_m_s"],
            "path_cost_of_transport": s["path_cost_of_transport"], "cpg_frequency_hz": s["cpg_frequency_hz"],
            "completed": s["course"]["completed"], "segments": segments}


def command(cfg: WalkConfig, volts: dict[str, float] | None = None) -> str:
    """The flags that walk ``cfg`` again, apart from ``--model``, ``--course`` and ``--seed`` (the program first)."""
    base = WalkConfig()
    flags = ["--no-video", "--duration-s", f"{cfg.walk_duration_s:g}"]
    if cfg.open_loop_voltage_v is not None:
        flags += ["--open-loop-voltage", f"{cfg.open_loop_voltage_v:g}"]
    if cfg.sensor_gain != base.sensor_gain:
        flags += ["--sensor-gain", repr(cfg.sensor_gain)]
    if cfg.sensor_offset_v != base.sensor_offset_v:
        flags += ["--sensor-offset-v", repr(cfg.sensor_offset_v)]
    if cfg.reflexes != base.reflexes:
        flags += ["--reflexes", cfg.reflexes]
    if cfg.feedback != base.feedback:
        flags += ["--feedback", cfg.feedback]
    if volts:
        return f"{SEGMENT_WALK} --segment-voltages {format_segment_voltages(volts)} " + shlex.join(flags)
    return "scpg robot " + shlex.join(flags)


# --- the verdict ---------------------------------------------------------------------------------------------

def summary(rows: list[dict]) -> dict:
    """Some walks (one contender, its seeds) as the verdict reads them: totals, means and sds over the seeds."""
    def stats(key, rs=rows):
        xs = [r[key] for r in rs if r.get(key) is not None]
        return (float(np.mean(xs)), float(np.std(xs))) if xs else (None, None)

    falls = [r["falls"] for r in rows]
    out = {"walks": len(rows), "falls": int(sum(falls)), "falls_per_seed": float(np.mean(falls)),
           "falls_sd": float(np.std(falls))}
    for k in ("falls_reset", "ground_falls_missed", "jams"):
        out[k] = int(sum(r[k] for r in rows))
    out["path_speed_m_s"], out["path_speed_sd"] = stats("path_speed_m_s")
    out["path_cost_of_transport"], out["path_cost_of_transport_sd"] = stats("path_cost_of_transport")
    out["cpg_frequency_hz"], _ = stats("cpg_frequency_hz")
    segs = {}
    for i, seg in enumerate(rows[0]["segments"] if rows else []):
        at = [r["segments"][i] for r in rows if r["segments"][i]["reached"]]
        entry = {"reached": len(at)}
        if len(at) == len(rows):        # the verdict's spread needs every seed
            f = [a["falls"] for a in at]
            entry.update({"falls": int(sum(f)), "falls_per_seed": float(np.mean(f)), "falls_sd": float(np.std(f))})
        for k in ("path_speed_m_s", "path_cost_of_transport", "cpg_frequency_hz", "time_s"):
            entry[k], entry[k.replace("_m_s", "") + "_sd" if k == "path_speed_m_s" else k + "_sd"] = stats(k, at)
        segs[seg["name"]] = entry
    out["segments"] = segs
    return out


def _spread(a: dict, b: dict, key: str) -> float:
    return max(a.get(f"{key}_sd") or 0.0, b.get(f"{key}_sd") or 0.0)


def _fewer_falls(x: dict, y: dict) -> bool:
    return (x["falls"] < y["falls"] and x["falls"] <= FALLS_WIN * y["falls"]
            and y["falls_per_seed"] - x["falls_per_seed"] > _spread(x, y, "falls"))


def _better_efficiency(x: dict, y: dict) -> str | None:
    c, cb = x.get("path_cost_of_transport"), y.get("path_cost_of_transport")
    s, sb = x.get("path_speed_m_s"), y.get("path_speed_m_s")
    if None in (c, cb, s, sb):
        return None
    if cb - c > _spread(x, y, "path_cost_of_transport") and s >= SPEED_KEEP * sb:
        return "cost_of_transport"
    if s - sb > _spread(x, y, "path_speed") and c <= COT_KEEP * cb:
        return "speed"
    return None


def verdict(contender: dict, baseline: dict) -> str:
    """``win: <why>``, ``loss: <why>`` or ``tie`` (the module docstring's rule) of two :func:`summary` records."""
    if _fewer_falls(contender, baseline):
        return "win: falls"
    if _fewer_falls(baseline, contender):
        return "loss: falls"
    ours, theirs = _better_efficiency(contender, baseline), _better_efficiency(baseline, contender)
    if ours and not theirs:
        return f"win: {ours}"
    if theirs and not ours:
        return f"loss: {theirs}"
    return "tie"


def best_of(options: dict) -> object:
    """The key of ``options`` (``{key: summary}``) best by :func:`verdict`: most wins less losses against the
    others, then the faster along the path, then the first."""
    def score(k):
        vs = [verdict(options[k], options[j]) for j in options if j != k]
        return (sum(v.startswith("win") for v in vs) - sum(v.startswith("loss") for v in vs),
                options[k].get("path_speed_m_s") or 0.0)
    keys = list(options)
    return max(keys, key=lambda k: (score(k), -keys.index(k)))


def tuning_score(s: dict, reference: dict) -> float:
    """CMA-ES's objective, smaller is better: falls per seed, then CoT and speed relative to ``reference``."""
    ref_c = reference.get("path_cost_of_transport") or 1.0
    ref_s = reference.get("path_speed_m_s") or 1.0
    c = s.get("path_cost_of_transport")
    return (s["falls_per_seed"] + (c / ref_c if c is not None else 10.0)
            - (s.get("path_speed_m_s") or 0.0) / max(abs(ref_s), 1e-3))


# --- the study -----------------------------------------------------------------------------------------------

def study_fingerprint(base: WalkConfig, voltages, tune_seeds, seeds, cma_budget) -> str:
    from scpg.model.leg_feedback import LegFeedback
    from scpg.model.presets import paper_network
    from scpg.robot.simulation.gait_quality import QUALITY_VERSION

    study = (__version__, asdict(base), tuple(voltages), tuple(tune_seeds), tuple(seeds), cma_budget,
             CMA_POPSIZE, GAIN_BOUNDS, OFFSET_BOUNDS_V, repr(paper_network()), QUALITY_VERSION, repr(LegFeedback()))
    return hashlib.sha256(repr(study).encode()).hexdigest()[:16]


def robot_adaptation(out: str | Path, model: str = "quadruped", course: str = "mixed",
                     seeds: Sequence[int] = (11, 12), tune_seeds: Sequence[int] = (1, 2),
                     voltages: Sequence[float] = VOLTAGES, duration_s: float | None = None,
                     cma_budget: int = CMA_BUDGET, progress: bool = False, scheduler: str = INLINE,
                     workers: int | None = None) -> dict:
    """Run the contest (resuming from ``out``), write verdict.csv, verdict.md, report.json and adaptation.png;
    return the report. ``duration_s`` None: the course's own (every robot meets every segment)."""
    from scpg.errors import ConfigError, check_choice, check_number
    from scpg.robot.compose import COURSES

    check_choice("course", course, list(COURSES))

    if set(seeds) & set(tune_seeds):
        raise ConfigError(f"seeds = {sorted(set(seeds) & set(tune_seeds))} are also tuning seeds; allowed: "
                          "evaluation seeds the tuning never saw")
    if not seeds or not tune_seeds or not voltages:
        raise ConfigError("seeds, tune_seeds and voltages must each name at least one")
    for v in voltages:
        check_voltage(v, "voltages")
    check_number("cma_budget", cma_budget, low=2, high=1000, integer=True)
    base = WalkConfig(model=model, course=course,
                      duration_s=COURSES[course].duration_s if duration_s is None else duration_s)
    out = Path(out)
    study = StudyContext(out, scheduler, workers, progress)
    fp = study_fingerprint(base, voltages, tune_seeds, seeds, cma_budget)

    def walks(name: str, seeds_, volts=None, **fields) -> list:
        return [(f"{name}_seed={s}", walk_row, (replace(base, seed=s, **fields), volts, name)) for s in seeds_]

    def chunks(tasks):
        return run_chunks("robot-adaptation", fp, tasks, ctx, one_dict)

    with study.connected() as ctx:
        tasks = []
        for v in voltages:
            tasks += walks(f"tune_{v:g}V", tune_seeds, open_loop_voltage_v=v)
            tasks += walks(f"tune_reflexes_{v:g}V", tune_seeds, open_loop_voltage_v=v, reflexes="full")
            for name, mode in SPIKING.items():
                tasks += walks(f"tune_{name}_{v:g}V", tune_seeds, open_loop_voltage_v=v, feedback=mode)
        tuned = chunks(tasks)

        def tuned_at(v, reflexes="none", feedback="none"):
            return summary([r for r in tuned if r["open_loop_voltage_v"] == v and r["reflexes"] == reflexes
                            and r.get("feedback", "none") == feedback])

        plain = {v: tuned_at(v) for v in voltages}
        withr = {v: tuned_at(v, reflexes="full") for v in voltages}
        spiking = {name: {v: tuned_at(v, feedback=mode) for v in voltages} for name, mode in SPIKING.items()}
        best = best_of(plain)
        best_reflexes = best_of(withr)
        best_spiking = {name: best_of(spiking[name]) for name in SPIKING}
        oracle = {}
        for name, seg in plain[best]["segments"].items():
            options = {v: plain[v]["segments"][name] for v in voltages if "falls" in plain[v]["segments"][name]}
            oracle[name] = best_of(options) if options else best
        conditioning, search = _cma_search(base, walks, chunks, tune_seeds, plain[best], cma_budget)
        cfgs = {"best_fixed": (dict(open_loop_voltage_v=best), None),
                "oracle": (dict(open_loop_voltage_v=oracle[next(iter(oracle))]), oracle),
                "closed": ({}, None),
                "closed_tuned": (dict(sensor_gain=conditioning[0], sensor_offset_v=conditioning[1]), None),
                "reflexes": (dict(open_loop_voltage_v=best_reflexes, reflexes="full"), None),
                "closed_reflexes": (dict(reflexes="full"), None),
                **{name: (dict(open_loop_voltage_v=best_spiking[name], feedback=mode), None)
                   for name, mode in SPIKING.items()}}
        tasks = []
        for name, (fields, volts) in cfgs.items():
            tasks += walks(name, seeds, volts, **fields)
        controls = sorted({best_reflexes, *best_spiking.values()} - {best})
        for v in controls:                      # the fixed rhythm alone at the leg feedbacks' own voltages
            tasks += walks(f"fixed_{v:g}V", seeds, open_loop_voltage_v=v)
        rows = chunks(tasks)
    per = {m: summary([r for r in rows if r["contender"] == m]) for m in CONTENDERS}
    for m in CONTENDERS:
        fields, volts = cfgs[m]
        per[m]["command"] = command(replace(base, **fields), volts)
        per[m]["verdict"] = "baseline" if m == "best_fixed" else verdict(per[m], per["best_fixed"])
        per[m]["verdict_vs_matched"] = (per[m]["verdict"] if m not in WITH_REFLEXES else
                                        "baseline" if m == "reflexes" else verdict(per[m], per["reflexes"]))
    same = {v: summary([r for r in rows if r["contender"] == f"fixed_{v:g}V"]) for v in controls}
    same[best] = per["best_fixed"]
    for m in CONTENDERS:
        v = {"reflexes": best_reflexes, **best_spiking}.get(m)
        per[m]["verdict_vs_same_voltage"] = ("baseline" if m == "best_fixed" else "n/a" if v is None else
                                             verdict(per[m], same[v]))
    report = {"model": model, "course": course, "duration_s": base.duration_s, "seeds": list(seeds),
              "tuning_seeds": list(tune_seeds), "voltages": list(voltages), "best_fixed_voltage_v": best,
              "reflexes_voltage_v": best_reflexes, "spiking_legs_voltage_v": best_spiking["spiking_legs"],
              "spiking_load_voltage_v": best_spiking["spiking_load"],
              "same_voltage_controls": {f"{v:g}": same[v] for v in controls},
              "oracle_voltages_v": oracle,
              "closed_tuned": {"sensor_gain": conditioning[0], "sensor_offset_v": conditioning[1], "search": search},
              "tuning": {f"{v:g}": {"plain": plain[v], "reflexes": withr[v],
                                    **{name: spiking[name][v] for name in SPIKING}} for v in voltages},
              "contenders": per,
              "segments": list(per["best_fixed"]["segments"])}
    with staged(out) as tmp:
        _write_csv(report, tmp / "verdict.csv")
        (tmp / "report.json").write_text(dumps(report, indent=2) + "\n")
        (tmp / "verdict.md").write_text(_table(report))
        _figure(report, tmp / "adaptation.png")
    return report


def _cma_search(base, walks, chunks, tune_seeds, reference, budget) -> tuple[tuple[float, float], dict]:
    """The seeded CMA-ES over (gain, offset_v) on the tuning seeds; every candidate's walks are chunks."""
    import cma

    lo, hi = np.array([GAIN_BOUNDS[0], OFFSET_BOUNDS_V[0]]), np.array([GAIN_BOUNDS[1], OFFSET_BOUNDS_V[1]])
    popsize = min(CMA_POPSIZE, budget)
    es = cma.CMAEvolutionStrategy([1.0, 0.0], 1.0, {"seed": 1, "popsize": popsize, "bounds": [list(lo), list(hi)],
                                                    "verbose": -9, "maxfevals": budget})
    tried = []
    generation = 0
    while len(tried) + popsize <= budget:
        xs = es.ask()
        cands = [(round(float(np.clip(x[0], lo[0], hi[0])), 4), round(float(np.clip(x[1], lo[1], hi[1])), 4))
                 for x in xs]
        tasks = []
        for i, (g, o) in enumerate(cands):
            tasks += walks(f"cma_{generation}_{i}", tune_seeds, sensor_gain=g, sensor_offset_v=o)
        rows = chunks(tasks)
        scores = []
        for i, c in enumerate(cands):
            s = summary([r for r in rows if r["contender"] == f"cma_{generation}_{i}"])
            scores.append(tuning_score(s, reference))
            tried.append({"generation": generation, "sensor_gain": c[0], "sensor_offset_v": c[1], "score": scores[-1],
                          "falls": s["falls"], "path_speed_m_s": s["path_speed_m_s"],
                          "path_cost_of_transport": s["path_cost_of_transport"]})
        es.tell(xs, scores)
        generation += 1
    best = min(range(len(tried)), key=lambda i: (tried[i]["score"], i))
    return ((tried[best]["sensor_gain"], tried[best]["sensor_offset_v"]),
            {"method": "cma", "popsize": popsize, "budget": budget, "seed": 1, "x0": [1.0, 0.0], "sigma0": 1.0,
             "tried": tried})


def csv_columns(segments: Sequence[str]) -> list[str]:
    cols = ["contender", "command", "falls", "falls_reset", "ground_falls_missed", "jams", "path_speed_m_s",
            "path_speed_sd", "path_cost_of_transport", "path_cost_of_transport_sd", "cpg_frequency_hz"]
    for s in segments:
        cols += [f"{s}_path_speed_m_s", f"{s}_path_cost_of_transport", f"{s}_cpg_frequency_hz"]
    return cols + ["verdict", "verdict_vs_matched", "verdict_vs_same_voltage"]


def _write_csv(report: dict, path: Path) -> None:
    segments = report["segments"]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=csv_columns(segments))
        w.writeheader()
        for m, p in report["contenders"].items():
            row = {k: p.get(k) for k in csv_columns(()) if k != "contender"}
            row["contender"] = m
            for s in segments:
                for k in ("path_speed_m_s", "path_cost_of_transport", "cpg_frequency_hz"):
                    row[f"{s}_{k}"] = p["segments"][s].get(k)
            w.writerow(row)


def _fmt(x, digits=3) -> str:
    return "n/a" if x is None or x != x else f"{x:.{digits}f}"


def _table(report: dict) -> str:
    c = report["contenders"]
    ct = report["closed_tuned"]
    lines = [f"# {report['model']} on the {report['course']} course: adaptation against the best open loop", "",
             f"Evaluation seeds {report['seeds']}, tuning seeds {report['tuning_seeds']}, {report['duration_s']:g} s "
             f"per walk. best_fixed {report['best_fixed_voltage_v']:g} V; reflexes {report['reflexes_voltage_v']:g} V "
             f"with --reflexes full; spiking_legs {report['spiking_legs_voltage_v']:g} V with --feedback spiking-legs; "
             f"spiking_load {report['spiking_load_voltage_v']:g} V with --feedback spiking-load; "
             "oracle per segment: " + format_segment_voltages(report["oracle_voltages_v"])
             + f" (switched by position); closed_tuned gain {ct['sensor_gain']:g}, offset {ct['sensor_offset_v']:g} V "
             f"(seeded CMA-ES, {len(ct['search']['tried'])} candidates).", "",
             "Falls: reset-rule falls + ground-rule falls the reset rule missed + jams. Verdict: falls first (a win "
             f"needs <= {FALLS_WIN:g} x the baseline's), then path CoT at >= {SPEED_KEEP:g} x its path speed or path "
             f"speed at <= {COT_KEEP:g} x its CoT; a difference counts only beyond the seeds' sd. 'vs same voltage': "
             "a leg feedback at its own fixed voltage against the fixed rhythm alone at that voltage, on the same "
             "seeds (" + (", ".join(f"{v} V" for v in report["same_voltage_controls"]) or "none") + " walked for it).",
             "",
             "| contender | falls (reset, ground missed, jams) | path speed (m/s, sd) | path CoT (sd) | CPG (Hz) "
             "| verdict | vs matched | vs same voltage | command |",
             "|---|---|---|---|---|---|---|---|---|"]
    for m, p in c.items():
        lines.append(f"| {m} | {p['falls']} ({p['falls_reset']}, {p['ground_falls_missed']}, {p['jams']}) | "
                     f"{_fmt(p['path_speed_m_s'])} ({_fmt(p['path_speed_sd'])}) | "
                     f"{_fmt(p['path_cost_of_transport'], 2)} ({_fmt(p['path_cost_of_transport_sd'], 2)}) | "
                     f"{_fmt(p['cpg_frequency_hz'], 2)} | {p['verdict']} | {p['verdict_vs_matched']} | "
                     f"{p['verdict_vs_same_voltage']} | `{p['command']}` |")
    lines += ["", "Per segment, path speed (m/s) / path CoT:", "",
              "| contender | " + " | ".join(report["segments"]) + " |",
              "|---|" + "---|" * len(report["segments"])]
    for m, p in c.items():
        lines.append(f"| {m} | " + " | ".join(
            f"{_fmt(p['segments'][s]['path_speed_m_s'])} / {_fmt(p['segments'][s]['path_cost_of_transport'], 2)}"
            for s in report["segments"]) + " |")
    return "\n".join(lines) + "\n"


def _figure(report: dict, path: Path) -> None:
    from scpg.plotting import figure, save_figure

    segs = report["segments"]
    fig, ax = figure(3, 1, figsize=(10, 8), sharex=True)
    x = np.arange(len(segs))
    for m, p in report["contenders"].items():
        for a, k in zip(ax, ("path_speed_m_s", "path_cost_of_transport", "cpg_frequency_hz")):
            ys = [p["segments"][s].get(k) for s in segs]
            a.plot(x, [np.nan if y is None else y for y in ys], marker="o", label=m)
    for a, label in zip(ax, ("path speed (m/s)", "path cost of transport", "CPG frequency (Hz)")):
        a.set_ylabel(label)
        a.grid(alpha=0.3)
    ax[-1].set_xticks(x, segs, rotation=20, fontsize=8)
    ax[0].legend(fontsize=7, ncol=3)
    fig.suptitle(f"{report['model']} on the {report['course']} course: contenders along its segments", fontsize=9)
    save_figure(fig, path)


# --- the oracle's own walk: `python -m scpg.robot.studies.adaptation --segment-voltages ...` --------------------

def main(argv: Sequence[str] | None = None) -> int:
    """``scpg robot`` with ``--segment-voltages NAME=V,...``: the open-loop voltage switched per course segment."""
    import argparse

    from scpg.flags import add_options, options_of
    from scpg.robot.simulation.report import write_walk

    p = argparse.ArgumentParser(prog=SEGMENT_WALK, description=main.__doc__)
    add_options(p, WalkConfig, defaults={"video": True})       # every flag of `scpg robot`
    p.add_argument("--gif", action="store_true", help="write walk.gif instead of walk.mp4")
    p.add_argument("--mcap", action="store_true", help="also write walk.mcap (as scpg robot --mcap)")
    p.add_argument("--out", type=Path, default=Path("out/robot"), help="output folder (default out/robot)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.add_argument("--segment-voltages", required=True, metavar="NAME=V,...",
                   help="the open-loop voltage per course segment (others: --open-loop-voltage)")
    args = p.parse_args(argv)
    cfg = WalkConfig(**options_of(args, WalkConfig))
    summary_ = write_walk(segment_walk(cfg, parse_segment_voltages(args.segment_voltages)), args.out,
                          "walk.gif" if args.gif else "walk.mp4", mcap=args.mcap)
    if args.json:
        print(dumps(summary_))
    else:
        print(f"{cfg.model}: {summary_['path_speed_m_s']:.3f} m/s along the path, {summary_['falls']} falls; "
              f"wrote {args.out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
