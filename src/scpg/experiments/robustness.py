"""How robust a preset is to the hardware: every Ref rate on the three numerics, under device mismatch, every role.

Three measurements, each on seeds no calibration uses (:data:`SEEDS`, 70 000-70 199):

``numerics``  the full network at each constant Ref rate on float (``native``), sPyNNaker's s16.15
              (``spinnaker-emulated``) and Loihi's integer arithmetic (``loihi-emulated``): the healthy fraction
              (:class:`~scpg.analysis.bursts.RhythmCriteria`), the A+B frequency and the worst seed;
``mismatch``  the same sweep on float with every weight, I_st and threshold jittered per synapse or cell
              (:class:`~scpg.model.mismatch.Mismatch`, +-10 % uniform by default, drawn from each seed);
``roles``     each role of the paper's topology removed (weight 0), against the intact network
              (:data:`~scpg.experiments.calibration.objective.ROLE_EFFECTS` says how each role's effect is read).

Command (about 20 minutes on 2 cores for the default 200 seeds; resumable)::

    python -m scpg.experiments.robustness --preset paper --out docs/results/robustness/paper --work out/robustness.work

writes ``<out>/robustness.json`` and ``<out>/robustness.md`` (the checks of :func:`checks` and the tables).
Its chunks (``--work``, default ``<out>/work``) are written as they finish: a killed run resumes where it stopped.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from scpg.analysis.bursts import RhythmCriteria
from scpg.errors import ConfigError, check_output_folder
from scpg.model.mismatch import Mismatch
from scpg.records import dumps

#: The numerics every Ref rate is measured on: float, SpiNNaker's fixed point, Loihi's integers.
NUMERICS = ("native", "spinnaker-emulated", "loihi-emulated")
#: Seeds no fit, selection, ablation or validation of ``scpg calibrate`` uses.
SEEDS = tuple(range(70_000, 70_200))
RATES_HZ = tuple(float(r) for r in range(0, 181, 20))

@dataclass(frozen=True)
class RobustnessSettings:
    """What is measured (seeds, Ref rates in Hz, durations in ms) and the bars (fractions, Hz)."""

    seeds: tuple[int, ...] = SEEDS
    rates_hz: tuple[float, ...] = RATES_HZ
    duration_ms: float = 4000.0
    transient_ms: float = 300.0
    numerics: tuple[str, ...] = NUMERICS
    mismatch: Mismatch = field(default_factory=Mismatch)
    role_seeds: tuple[int, ...] = tuple(range(71_000, 71_040))
    role_rates_hz: tuple[float, ...] = (0.0, 60.0, 120.0, 180.0)
    criteria: RhythmCriteria = field(default_factory=RhythmCriteria)
    chunk_seeds: int = 25                 # seeds per task of an emulation (a native task is one batch)
    min_healthy: float = 0.995            # every numeric, every rate
    min_healthy_mismatch: float = 0.95    # under mismatch, every rate
    min_role_effect_hz: float = 0.3
    spinnaker_ab_hz: tuple[float, float] = (10.5, 13.0)   # the SpiNNaker emulation's CPG_AB alone


def _network(params: dict, kind: str):
    from scpg.model.presets import cpg_ab_network, paper_network

    return cpg_ab_network(**params) if kind == "ab" else paper_network(**params)


def _rows(results, s: RobustnessSettings) -> list[dict]:
    from scpg.experiments.calibration.objective import measure

    return [measure(r, s.transient_ms, s.criteria) for r in results]


def _task(arg) -> list[dict]:
    """A task: ``(kind, params, numeric, rate_hz, seeds, settings as a dict, removed projections)`` -> one
    :func:`~scpg.experiments.calibration.objective.measure` row per seed."""
    from scpg.backends.registry import get_backend
    from scpg.experiments.calibration.objective import ablated
    from scpg.sensors.schedule import constant

    kind, params, numeric, rate, seeds, sd, removed = arg
    s = settings_from_dict(sd)
    net = ablated(_network(params, kind), [tuple(p) for p in removed])
    seeds = list(seeds)
    if numeric == "native":
        steps = int(round(s.duration_ms / net.dt))
        rates = np.full((len(seeds), steps), float(rate))
        res = get_backend("native").run(net, None, s.duration_ms, seeds, rates_hz=rates,
                                        mismatch=s.mismatch if kind == "mismatch" else None)
    else:
        res = get_backend(numeric).run(net, constant(float(rate), "Hz"), s.duration_ms, seeds)
    return [{k: v for k, v in row.items() if k != "windows_hz"} for row in _rows(res, s)]


def settings_from_dict(d: dict) -> RobustnessSettings:
    d = dict(d)
    d["mismatch"] = Mismatch(**d["mismatch"])
    d["criteria"] = RhythmCriteria(**d["criteria"])
    for k in ("seeds", "rates_hz", "numerics", "role_seeds", "role_rates_hz", "spinnaker_ab_hz"):
        d[k] = tuple(d[k])
    return RobustnessSettings(**d)


def _condition(rows: list[dict]) -> dict:
    from scpg.experiments.calibration.objective import Condition

    return Condition.of(rows).to_json()


def measure_robustness(params: dict, s: RobustnessSettings, out: Path, scheduler: str = "local",
                       workers: int | None = None, progress: bool = True) -> dict:
    """Every measurement of the module docstring for the free parameters ``params`` (nA, ms); chunks in ``out``."""
    from scpg.experiments.calibration.objective import ROLES
    from scpg.studies import StudyContext, rows_of_dicts, run_chunks

    sd = asdict(s)
    tasks = []
    for numeric in s.numerics:
        step = len(s.seeds) if numeric == "native" else s.chunk_seeds
        for r in s.rates_hz:
            for i in range(0, len(s.seeds), step):
                chunk = s.seeds[i:i + step]
                tasks.append((f"numerics-{numeric}-ref{r:g}-{i}", ("numerics", numeric, r),
                              ("numerics", params, numeric, r, chunk, sd, [])))
        for i in range(0, len(s.seeds), step):
            tasks.append((f"cpg-ab-{numeric}-{i}", ("ab", numeric), ("ab", params, numeric, 0.0, s.seeds[i:i + step],
                                                                     sd, [])))
    for r in s.rates_hz:
        tasks.append((f"mismatch-ref{r:g}", ("mismatch", "native", r), ("mismatch", params, "native", r, s.seeds, sd, [])))
    for name, projections in {"nothing": (), **ROLES}.items():
        for r in s.role_rates_hz:
            key = "roles-" + hashlib.sha256(name.encode()).hexdigest()[:8] + f"-ref{r:g}"
            tasks.append((key, ("roles", name, r), ("roles", params, "native", r, s.role_seeds, sd,
                                                     [list(p) for p in projections])))
    fp = fingerprint(params, s)
    ctx = StudyContext(out, scheduler, workers, progress)
    with ctx.connected() as c:
        done = run_chunks("robustness", fp, [(k, _task, a) for k, _, a in tasks], c, rows_of_dicts,
                          cost=lambda a: len(a[4]) * (1.0 if a[2] == "native" else 8.0))
    grouped: dict = {}
    for (_, label, _), rows in zip(tasks, done):
        grouped.setdefault(label, []).extend(rows)
    numerics = {n: {f"{r:g}": _condition(grouped[("numerics", n, r)]) for r in s.rates_hz} for n in s.numerics}
    mismatch = {f"{r:g}": _condition(grouped[("mismatch", "native", r)]) for r in s.rates_hz}
    cpg_ab = {n: _condition(grouped[("ab", n)]) for n in s.numerics}
    roles = role_table({name: {r: _condition(grouped[("roles", name, r)]) for r in s.role_rates_hz}
                        for name in ("nothing", *ROLES)})
    return {"parameters": params, "settings": json.loads(json.dumps(sd)), "numerics": numerics, "cpg_ab": cpg_ab,
            "mismatch": mismatch, "roles": roles}


#: The settings that only judge (the bars), left out of the study's fingerprint: changing a bar re-measures nothing.
BARS = ("min_healthy", "min_healthy_mismatch", "min_role_effect_hz", "spinnaker_ab_hz")


def fingerprint(params: dict, s: RobustnessSettings) -> str:
    """What the measured rows depend on: the parameters and the settings less :data:`BARS`."""
    measured = {k: v for k, v in asdict(s).items() if k not in BARS}
    return hashlib.sha256(json.dumps([params, measured], sort_keys=True, default=str).encode()).hexdigest()[:16]


def role_table(conditions: dict[str, dict[float, dict]]) -> list[dict]:
    """Per role: its frequency (Hz, from the burst intervals) and healthy fraction at each rate, the change
    against the intact network, how its effect is read (:data:`~scpg.experiments.calibration.objective.ROLE_EFFECTS`)
    and the effect."""
    from scpg.experiments.calibration.objective import ROLE_EFFECTS, role_reading_effect

    intact = conditions["nothing"]
    rates = sorted(intact)
    rows = []
    for name, by_rate in conditions.items():
        if name == "nothing":
            continue
        f = [by_rate[r]["interval_mean_hz"] for r in rates]
        f0 = [intact[r]["interval_mean_hz"] for r in rates]
        reading = ROLE_EFFECTS[name]
        effect = role_reading_effect(reading, f0, f)
        rows.append({"removed": name, "reading": reading, "effect": effect,
                     "frequency_hz": {f"{r:g}": x for r, x in zip(rates, f)},
                     "healthy": {f"{r:g}": by_rate[r]["healthy_fraction"] for r in rates},
                     "delta_hz": {f"{r:g}": x - x0 for r, x, x0 in zip(rates, f, f0)}})
    return rows


def checks(record: dict, s: RobustnessSettings) -> dict[str, bool]:
    """The robust preset's bars on a :func:`measure_robustness` record."""
    out = {}
    for n, sweep in record["numerics"].items():
        out[f"{n}: >= {100 * s.min_healthy:g} % healthy at every Ref rate"] = all(
            c["healthy_fraction"] >= s.min_healthy for c in sweep.values())
    lo, hi = s.spinnaker_ab_hz
    ab = record["cpg_ab"].get("spinnaker-emulated")
    if ab is not None:
        out[f"spinnaker-emulated: CPG_AB alone in {lo:g}-{hi:g} Hz"] = lo <= ab["mean_hz"] <= hi
    mm = record["mismatch"]
    out[f"mismatch: >= {100 * s.min_healthy_mismatch:g} % healthy at every Ref rate"] = all(
        c["healthy_fraction"] >= s.min_healthy_mismatch for c in mm.values())
    means = [c["mean_hz"] for c in mm.values()]
    out["mismatch: mean sweep strictly rising"] = all(b > a for a, b in zip(means, means[1:]))
    for row in record["roles"]:
        out[f"role {row['removed']!r} acts ({row['reading']}, >= {s.min_role_effect_hz:g})"] = (
            row["effect"] >= s.min_role_effect_hz)
    return out


def report(record: dict, s: RobustnessSettings, title: str) -> str:
    """The record as markdown: the checks, then one table per measurement."""
    lines = [f"# Robustness of {title}", "",
             f"{len(s.seeds)} seeds ({min(s.seeds)}-{max(s.seeds)}) x {len(s.rates_hz)} Ref rates, "
             f"{s.duration_ms:g} ms each, {s.transient_ms:g} ms transient; roles on {len(s.role_seeds)} seeds. "
             f"Mismatch: weight +-{100 * s.mismatch.weight:g} %, I_st +-{100 * s.mismatch.i_offset:g} %, "
             f"threshold +-{100 * s.mismatch.threshold:g} % (uniform, per synapse or cell).", "",
             "| check | met |", "|---|---|"]
    lines += [f"| {k} | {'yes' if v else 'NO'} |" for k, v in checks(record, s).items()]
    for title_, sweeps in (("Every Ref rate on each numeric", record["numerics"]),
                           ("Under device mismatch (float)", {"mismatch": record["mismatch"]})):
        lines += ["", f"## {title_}", "", "| numeric | Ref (Hz) | healthy | mean (Hz) | sd (Hz) | worst seed |",
                  "|---|---|---|---|---|---|"]
        for n, sweep in sweeps.items():
            for r, c in sweep.items():
                lines.append(f"| {n} | {r} | {c['healthy_fraction']:.3f} | {c['mean_hz']:.2f} | {c['sd_hz']:.2f} | "
                             f"{c['worst_seed']} (alternation {c['worst_alternation']:.2f}, gap "
                             f"{c['worst_gap_ms']:.0f} ms) |")
    lines += ["", "## CPG_AB alone (2.2 nA, no Ref) on each numeric", "",
              "| numeric | healthy | mean (Hz) | sd (Hz) | min-max (Hz) |", "|---|---|---|---|---|"]
    for n, c in record["cpg_ab"].items():
        lines.append(f"| {n} | {c['healthy_fraction']:.3f} | {c['mean_hz']:.2f} | {c['sd_hz']:.2f} | "
                     f"{c['min_hz']:.2f}-{c['max_hz']:.2f} |")
    rates = list(record["roles"][0]["delta_hz"]) if record["roles"] else []
    lines += ["", "## Every role removed (float)", "",
              "| removed | read as | effect | " + " | ".join(f"Δ at {r} Hz" for r in rates) + " | healthy |",
              "|---|---|---|" + "---|" * len(rates) + "---|"]
    for row in record["roles"]:
        lines.append(f"| {row['removed']} | {row['reading']} | {row['effect']:.2f} Hz | "
                     + " | ".join(f"{row['delta_hz'][r]:+.2f}" for r in rates)
                     + f" | {min(row['healthy'].values()):.2f} |")
    return "\n".join(lines) + "\n"


def preset_parameters(source: str) -> dict:
    """The free parameters of a calibrated preset name (``paper``, ``paper-v3``, ...) or a calibration record file."""
    from scpg.model.presets import CALIBRATIONS, calibrated_parameters

    if source in CALIBRATIONS:
        return calibrated_parameters(source)
    try:
        return dict(json.loads(Path(source).read_text())["parameters"])
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ConfigError(f"preset = {source!r} is neither a calibrated preset nor a record ({type(err).__name__}); "
                          f"allowed: {', '.join(CALIBRATIONS)} or a JSON file with 'parameters'") from None


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m scpg.experiments.robustness", description=__doc__.split("\n")[0])
    parser.add_argument("--preset", default="paper", help="a calibrated preset or a calibration record (default paper)")
    parser.add_argument("--seeds", type=int, default=len(SEEDS), help="how many of the seeds from 70000 (default 200)")
    parser.add_argument("--out", required=True, help="folder for robustness.json and robustness.md")
    parser.add_argument("--work", default=None, help="folder of finished chunks, for resuming (default: <out>/work)")
    parser.add_argument("--scheduler", default="local", help="inline, local (default) or a Dask address")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--no-progress", action="store_true")
    a = parser.parse_args(argv)
    try:
        check_output_folder("--out", a.out)
        out = Path(a.out)
        params = preset_parameters(a.preset)
        s = RobustnessSettings(seeds=SEEDS[:max(1, min(a.seeds, len(SEEDS)))])
        work = Path(a.work) if a.work else out / "work"
        record = measure_robustness(params, s, work, a.scheduler, a.workers, not a.no_progress)
    except ConfigError as err:
        print(f"scpg: {err}", file=sys.stderr)
        return 2
    record["preset"] = a.preset
    (out / "robustness.json").write_text(dumps(record, indent=1) + "\n")
    (out / "robustness.md").write_text(report(record, s, a.preset))
    print(report(record, s, a.preset))
    return 0


if __name__ == "__main__":
    sys.exit(main())
