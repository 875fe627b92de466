"""The saved calibration is what the presets use, and re-evaluating it reproduces its scores."""

import json
from importlib import resources

import numpy as np
import pytest

from scpg.experiments.calibration import (SPACE, Settings, decode, encode, evaluate_trial, pareto_front,
                                          validation_checks)
from scpg.model.presets import PAPER_FREE_PARAMETERS, calibrated_parameters, paper_network, preset


def saved(name):
    return json.loads(resources.files("scpg.model").joinpath("calibration", name).read_text())


SAVED = saved("paper.json")


def test_preset_uses_the_saved_parameters():
    assert calibrated_parameters() == SAVED["parameters"]
    assert PAPER_FREE_PARAMETERS == SAVED["parameters"]  # the code's defaults are kept in step
    w = {(p.pre, p.post): p.weight for p in paper_network().projections}
    p = SAVED["parameters"]
    assert w[("A", "B")] == p["w_cross"] and w[("P1", "A")] == p["w_1_a"] and w[("P1", "B")] == p["w_1_b"]
    assert w[("P2", "A")] == p["w_2_a"] and w[("P2", "B")] == p["w_2_b"]
    assert paper_network().population("A").parameters.tau_refrac == p["tau_refrac"]


def test_the_first_calibration_stays_loadable_as_paper_v1():
    """paper-v1 tied P1->A,B (``w_1_ab``) and P2->A,B (``w_2_ab``); both weights take the tied value."""
    v1 = saved("paper-v1.json")["parameters"]
    net = preset("paper-v1")
    w = {(p.pre, p.post): p.weight for p in net.projections}
    assert w[("P1", "A")] == w[("P1", "B")] == v1["w_1_ab"]
    assert w[("P2", "A")] == w[("P2", "B")] == v1["w_2_ab"]
    assert w[("A", "B")] == v1["w_cross"] and net.name == "paper-v1"
    assert net != paper_network()


def test_saved_fit_scores_are_reproducible():
    settings = Settings.from_dict(SAVED["settings"])
    rec = evaluate_trial((SAVED["parameters"], SAVED["settings"]))
    assert rec["paper_error"] == pytest.approx(SAVED["fit"]["paper_error"])
    assert rec["failure"] == pytest.approx(SAVED["fit"]["failure"])
    for condition, saved_values in SAVED["fit"]["metrics"].items():
        fresh = rec["metrics"][condition]
        assert {k: fresh[k] for k in saved_values} == pytest.approx(saved_values), condition
    assert set(settings.fit_seeds).isdisjoint(settings.validation_seeds)


def test_the_saved_record_is_consistent():
    """The front is non-dominated, the checks follow from the validation, the preset met its targets."""
    front = SAVED["pareto_front"]
    for r in front:
        assert not any(o["paper_error"] < r["paper_error"] and o["failure"] < r["failure"] for o in SAVED["trials"])
    assert SAVED["checks"] == validation_checks(SAVED["validation"])
    settings = Settings.from_dict(SAVED["settings"])
    assert SAVED["validation"]["n_seeds"] >= 100
    assert set(settings.validation_seeds).isdisjoint(settings.fit_seeds + settings.size40_seeds)
    assert len(SAVED["trials"]) == settings.trials + settings.refine_trials


def test_unit_cube_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(20):
        p = decode(rng.uniform(0, 1, len(SPACE)))
        for name, (lo, hi, kind) in SPACE.items():
            assert lo <= p[name] <= hi
        assert decode(encode(p)) == pytest.approx(p, rel=2e-4)


def test_pareto_front_keeps_only_non_dominated_trials():
    recs = [{"paper_error": e, "failure": f} for e, f in [(1, 0.5), (2, 0.0), (0.5, 1.0), (2, 0.5), (3, 0.0)]]
    assert [(r["paper_error"], r["failure"]) for r in pareto_front(recs)] == [(2, 0.0), (1, 0.5), (0.5, 1.0)]
