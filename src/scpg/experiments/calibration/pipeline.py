"""The calibration from end to end: search, choice, ablation and validation, resumable (:func:`calibrate`)."""

from __future__ import annotations

import hashlib
from dataclasses import asdict
from pathlib import Path
from typing import Callable

from scpg import __version__
from scpg.experiments.calibration.ablation import AblationRow, ablation, roles_act
from scpg.experiments.calibration.objective import Trial, scalar
from scpg.experiments.calibration.search import fingerprint, pareto_front, score_candidates, search
from scpg.experiments.calibration.settings import SPACE, WEIGHTS, Settings, Targets
from scpg.experiments.calibration.validation import validation, validation_checks
from scpg.model.presets import PAPER_FREE_PARAMETERS
from scpg.studies import StudyContext, rows_of_dicts, run_chunks


def choose(records: list[Trial], settings: Settings, ctx: StudyContext,
           say: Callable[[str], None]) -> tuple[Trial, list[AblationRow], list[dict]]:
    """The preset: the graded leg's ``shortlist`` best trials scored again on the selection seeds; in that
    order, the first whose four roles act (:func:`ablation`, :func:`roles_act`), else the best.

    Returns the chosen trial's record, its ablation rows, and the selection table.
    """
    graded = [r for r in records if r.leg == settings.legs[0].name]
    shortlist = sorted(graded, key=lambda r: scalar(r, settings))[: settings.shortlist]
    again = score_candidates("calibrate-selection", [r.params for r in shortlist], settings,
                              settings.selection_seeds, settings.selection_size40_seeds, ctx.under("selection"),
                              "select")
    table = sorted(({"trial": r.trial, "fit_graded_error": r.graded_error, "fit_failure": r.failure,
                     "graded_error": x.graded_error, "failure": x.failure, "errors": x.errors,
                     "eight_hz_error": x.eight_hz_error, "scalar": scalar(x, settings)}
                    for r, x in zip(shortlist, again)), key=lambda t: t["scalar"])
    by_trial = {r.trial: r for r in records}
    chosen = None
    for row in table[: settings.ablation_tries]:
        rec = by_trial[row["trial"]]
        rows = _ablation_chunk(rec.params, settings, ctx)
        row["role_effects_hz"] = {r.removed: r.effect_hz for r in rows if r.effect_hz is not None}
        say(f"trial {rec.trial}: on the selection seeds graded error {row['graded_error']:.3f}, failure "
            f"{row['failure']:.3f}; smallest role effect {min(row['role_effects_hz'].values()):.2f} Hz")
        if chosen is None:
            chosen = (rec, rows)
        if roles_act(rows):
            chosen = (rec, rows)
            break
    return chosen[0], chosen[1], table


def _ablation_task(arg) -> list[dict]:
    params, s = arg
    return [row.to_json() for row in ablation(params, Settings.from_dict(s))]


def _ablation_chunk(params: dict, settings: Settings, ctx: StudyContext) -> list[AblationRow]:
    key = hashlib.sha256(repr(sorted(params.items())).encode()).hexdigest()[:12]
    rows = run_chunks("calibrate-ablation", fingerprint(settings, "ablation"),
                      [(f"ablation-{key}", _ablation_task, (params, settings.to_dict()))],
                      ctx.under("ablation"), rows_of_dicts)[0]
    return [AblationRow.from_json(d) for d in rows]


def calibrate(settings: Settings = Settings(), work: str | Path = "out/calibration.work", scheduler: str = "inline",
              workers: int | None = None, progress: bool = True,
              say: Callable[[str], None] | None = None) -> dict:
    """Search, choose, ablate and validate; returns the record that ``scpg calibrate`` saves."""
    say = say or (lambda msg: None)
    with StudyContext(Path(work), scheduler, workers, progress).connected() as ctx:
        records = search(settings, ctx, say)
        chosen, ablation_rows, selection = choose(records, settings, ctx, say)
        params = {**{k: chosen.params[k] for k in SPACE}, **settings.fixed()}
        say("validating on held-out seeds")
        valid = validation(params, settings, ctx)
    front = pareto_front(records, settings)
    return {
        "parameters": {k: params[k] for k in PAPER_FREE_PARAMETERS},
        "chosen_trial": chosen.trial,
        "fit": {"metrics": chosen.metrics, **chosen.score.to_json()},
        "selection": selection,
        "validation": valid,
        "checks": validation_checks(valid, ablation_rows),
        "ablation": [r.to_json() for r in ablation_rows],
        "pareto_front": [r.front_json() for r in front],
        "trials": [r.to_json() for r in records],
        "space": {k: list(v) for k, v in SPACE.items()},
        "weights": dict(WEIGHTS),
        "settings": settings.to_dict(),
        "targets": asdict(Targets()),
        "optimiser": "cma CMAEvolutionStrategy (two legs: graded, eight-hz)",
        "scpg_version": __version__,
        "command": "scpg calibrate",
    }
