"""The saved calibration is what the preset uses, and re-evaluating it reproduces its scores."""

import json
from importlib import resources

import pytest

from scpg.experiments.calibration import Settings, Targets, evaluate_cpg_ab, evaluate_full
from scpg.model.presets import PAPER_FREE_PARAMETERS, calibrated_parameters, paper_network

SAVED = json.loads(resources.files("scpg.model").joinpath("calibration/paper.json").read_text())


def test_preset_uses_the_saved_parameters():
    assert calibrated_parameters() == SAVED["parameters"]
    assert PAPER_FREE_PARAMETERS == SAVED["parameters"]  # the code's defaults are kept in step
    net = paper_network()
    w = {(p.pre, p.post): p.weight for p in net.projections}
    assert w[("A", "B")] == SAVED["parameters"]["w_cross"] and w[("P1", "A")] == SAVED["parameters"]["w_1_ab"]


def test_saved_scores_are_reproducible():
    settings = Settings(**{k: tuple(v) if isinstance(v, list) else v for k, v in SAVED["settings"].items()})
    targets = Targets(**SAVED["targets"])
    full = evaluate_full(SAVED["parameters"], settings, targets)
    assert full == pytest.approx(SAVED["stage2_best"])
    ab = evaluate_cpg_ab(SAVED["parameters"], settings, targets)
    best1 = {k: v for k, v in SAVED["stage1_best"].items() if k not in ("w_cross", "tau_refrac")}
    assert ab == pytest.approx(best1)
