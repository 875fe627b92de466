"""The calibration's search: the seeded CMA-ES legs over the weights in log space, and the Pareto front."""

from __future__ import annotations

import hashlib
import math
from dataclasses import asdict, replace
from typing import Callable

import numpy as np

from scpg.experiments.calibration.objective import Trial, evaluate_generation, scalar, score
from scpg.experiments.calibration.settings import SPACE, WEIGHTS, Settings, Targets
from scpg.studies import StudyContext, rows_of_dicts, run_chunks


def encode(params: dict) -> np.ndarray:
    """Weights -> the unit cube of :data:`SPACE` (log space)."""
    return np.clip(np.array([math.log(params[k] / lo) / math.log(hi / lo) for k, (lo, hi) in SPACE.items()]), 0, 1)


def decode(x) -> dict:
    """The unit cube -> weights in nA (rounded to 4 significant decimals)."""
    return {k: round(lo * (hi / lo) ** float(u), 4)
            for u, (k, (lo, hi)) in zip(np.clip(np.asarray(x, float), 0.0, 1.0), SPACE.items())}


def fingerprint(settings: Settings, *extra) -> str:
    text = repr((settings.to_dict(), SPACE, WEIGHTS, asdict(Targets()), extra))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def score_candidates(name: str, params: list[dict], settings: Settings, seeds, seeds40, ctx: StudyContext,
                      prefix: str) -> list[Trial]:
    """Score ``params`` in chunks of ``chunk_candidates`` (one runner task each); records in order."""
    s = settings.to_dict()
    k = settings.chunk_candidates
    parts = [params[i:i + k] for i in range(0, len(params), k)]
    tasks = [(f"{prefix}-part{j}", evaluate_generation, (part, s, list(seeds), list(seeds40)))
             for j, part in enumerate(parts)]
    done = run_chunks(name, fingerprint(settings, name), tasks, ctx, rows_of_dicts)
    return [Trial(p, m, score(m, settings)) for p, m in zip(params, [m for d in done for m in d])]


def search(settings: Settings, ctx: StudyContext, say: Callable[[str], None]) -> list[Trial]:
    """Every leg's CMA-ES, generation by generation; returns every trial's record."""
    import cma

    records: list[Trial] = []
    for k, leg in enumerate(settings.legs):
        if leg.start == "best" and records:
            x0 = encode(min(records, key=lambda r: scalar(r, settings)).params)
        else:
            x0 = encode(dict(settings.start))
        es = cma.CMAEvolutionStrategy(list(x0), leg.sigma, {"seed": settings.search_seed + k, "verbose": -9,
                                                            "popsize": settings.popsize, "bounds": [0.0, 1.0]})
        if leg.start == "settings" and settings.score_start:
            es.inject([list(x0)], force=True)   # the start is the first candidate (moved where CMA's bound transform
            # moves points near a bound: paper-v4's start has w_cross on its bound)
        for g in range(leg.generations):
            xs = es.ask()
            params = [decode(x) for x in xs]
            recs = score_candidates("calibrate", params, settings, settings.fit_seeds, settings.size40_seeds,
                                     ctx, f"{leg.name}-gen{g:03d}")
            es.tell(xs, [scalar(r, settings, leg) for r in recs])
            n0 = len(records)
            records += [replace(r, trial=n0 + j, leg=leg.name, generation=g) for j, r in enumerate(recs)]
            best = min((r for r in records if r.leg == leg.name), key=lambda r: scalar(r, settings, leg))
            say(f"{leg.name} generation {g + 1}/{leg.generations}: best trial {best.trial}: graded error "
                f"{best.graded_error:.3f}, failure {best.failure:.3f}, 0 V steps "
                f"{best.metrics['steps_low_hz']:.2f} Hz")
    return records


def pareto_front(records: list[Trial], s: Settings | None = None) -> list[Trial]:
    """The trials no other trial beats on both (graded error + failure penalty, |8 Hz error|), by the first."""
    s = s or Settings()

    def key(r):
        return scalar(r, s), abs(r.eight_hz_error)

    keys = [key(r) for r in records]
    front = [r for r, (a, b) in zip(records, keys)
             if not any(x <= a and y <= b and (x < a or y < b) for x, y in keys)]
    return sorted(front, key=key)


# --------------------------------------------------------------------------- ablation and validation
