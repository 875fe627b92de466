"""The saved calibration is what the presets use, and re-evaluating it reproduces its scores."""

import json
from dataclasses import replace
from importlib import resources

import numpy as np
import pytest

from scpg.experiments.calibration import (
    PAPER_DIRECTIONS,
    ROLE_EFFECTS,
    SPACE,
    AblationRow,
    Score,
    Settings,
    Targets,
    Trial,
    decode,
    encode,
    evaluate_generation,
    graded_errors,
    pareto_front,
    r_squared,
    role_effect,
    role_reading_effect,
    roles_act,
    score,
    validation_checks,
)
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
    assert {proj.delay for proj in paper_network().projections} == {p["delay"]}


def test_the_earlier_calibrations_stay_loadable_as_paper_v1_and_paper_v2():
    """paper-v1 tied P1->A,B (``w_1_ab``) and P2->A,B (``w_2_ab``); paper-v2 is the robust preset before
    the graded one (its weights, delay 2 ms, tau_refrac 5 ms)."""
    v1 = saved("paper-v1.json")["parameters"]
    net = preset("paper-v1")
    w = {(p.pre, p.post): p.weight for p in net.projections}
    assert w[("P1", "A")] == w[("P1", "B")] == v1["w_1_ab"]
    assert w[("P2", "A")] == w[("P2", "B")] == v1["w_2_ab"]
    assert w[("A", "B")] == v1["w_cross"] and net.name == "paper-v1"
    v2 = saved("paper-v2.json")["parameters"]
    net2 = preset("paper-v2")
    w2 = {(p.pre, p.post): p.weight for p in net2.projections}
    assert w2[("P2", "A")] == v2["w_2_a"] == 0.0042 and w2[("B", "P2")] == v2["w_b_2"]
    assert net2.name == "paper-v2" and {p.delay for p in net2.projections} == {2.0}
    # paper-v3, the graded preset before the hardware's: one cross-inhibition weight for A<->B and P1<->P2
    v3 = saved("paper-v3.json")["parameters"]
    net3 = preset("paper-v3")
    w3 = {(p.pre, p.post): p.weight for p in net3.projections}
    assert "w_12" not in v3 and w3[("A", "B")] == w3[("P1", "P2")] == w3[("P2", "P1")] == v3["w_cross"] == 0.5849
    assert w3[("B", "P2")] == v3["w_b_2"] and net3.name == "paper-v3"
    now = {(p.pre, p.post): p.weight for p in paper_network().projections}
    assert now[("P1", "P2")] == SAVED["parameters"]["w_12"] != now[("A", "B")]
    assert len({net, net2, net3, paper_network()}) == 4


def test_saved_fit_scores_are_reproducible():
    """The chosen trial's fit metrics, recomputed from its weights on the fit seeds, are the saved ones."""
    s = Settings.from_dict(SAVED["settings"])
    weights = {k: SAVED["parameters"][k] for k in SPACE}
    m = evaluate_generation(([weights], s.to_dict(), list(s.fit_seeds), list(s.size40_seeds)))[0]
    assert set(m) == set(SAVED["fit"]["metrics"])
    for key, value in SAVED["fit"]["metrics"].items():
        assert m[key] == pytest.approx(value), key
    assert score(m, s).graded_error == pytest.approx(SAVED["fit"]["graded_error"])
    assert set(s.fit_seeds).isdisjoint(s.validation_seeds)


def test_the_saved_record_is_consistent():
    """The front is non-dominated, the checks follow from the validation, and the preset misses only what
    docs/model.md names: one run of the 2000 sweep runs (seed 50052 at Ref 180 Hz alternates at 0.86), the
    first 20 Hz step (1.22 Hz against 1.2) and R² (0.979 against 0.98), and the 10 nA caption (it weighs 0:
    at the paper's cells it conflicts with SpiNNaker's CPG_AB alone)."""
    s = Settings.from_dict(SAVED["settings"])
    trials = SAVED["trials"]
    assert len(trials) == s.trials and {t["leg"] for t in trials} == {leg.name for leg in s.legs}
    front = SAVED["pareto_front"]
    assert [t["trial"] for t in front] == [t.trial for t in pareto_front([Trial.from_json(d) for d in trials], s)]
    assert [Trial.from_json(d).front_json() for d in front] == front   # the record's entries read back whole
    assert SAVED["checks"] == validation_checks(SAVED["validation"], [AblationRow.from_json(d) for d in SAVED["ablation"]])
    assert SAVED["validation"]["n_seeds"] >= 200
    held_out = set(s.validation_seeds)
    for seen in (s.fit_seeds, s.size40_seeds, s.selection_seeds, s.selection_size40_seeds, s.ablation_seeds):
        assert held_out.isdisjoint(seen)
    missed = [k for k, ok in SAVED["checks"].items() if not ok]
    assert missed == ["every step 0.3-1.2 Hz", "sweep R² >= 0.98", "100 % healthy at every Ref rate",
                      "CPG_AB alone at 10 nA >= 1.5 x as fast as at 2.2 nA"], missed
    steps = SAVED["validation"]["sweep_steps_hz"]
    assert [k for k, d in enumerate(steps) if not 0.3 <= d <= 1.2] == [0] and steps[0] < 1.25
    assert SAVED["validation"]["sweep_r2"] > 0.975
    sweep = SAVED["validation"]["sweep"].values()
    assert sum(round((1 - c["healthy_fraction"]) * c["n"]) for c in sweep) == 1    # one run of 2000


def test_unit_cube_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(20):
        p = decode(rng.uniform(0, 1, len(SPACE)))
        for name, (lo, hi) in SPACE.items():
            assert lo <= p[name] <= hi
        assert decode(encode(p)) == pytest.approx(p, rel=2e-4)


def test_pareto_front_keeps_only_non_dominated_trials():
    s = Settings(failure_weight=10.0)
    recs = [Score({}, g, 0.0, e) for g, e in [(1, 0.5), (2, 0.0), (0.5, 1.0), (2, 0.5), (3, 0.0), (0.4, -2.0)]]
    assert [(r.graded_error, r.eight_hz_error) for r in pareto_front(recs, s)] == [
        (0.4, -2.0), (0.5, 1.0), (1, 0.5), (2, 0.0)]
    failing = Score({}, 0.1, 0.5, 0.0)   # 0.1 + 10 * 0.5 = 5.1: dominated
    assert failing not in pareto_front(recs + [failing], s)


def test_the_shape_terms_see_a_plateau_that_the_two_ends_miss():
    """paper-v2's sweep (9.7 Hz to 40 Hz, 12.4 Hz from 70 to 140 Hz) meets both ends within 0.5 Hz
    and is still penalised: six of its nine steps leave the 0.38-1.05 Hz band of the fit."""
    s, t = Settings(), Targets()
    plateau = [9.65, 9.72, 10.14, 11.14, 12.39, 12.46, 12.45, 12.62, 13.77, 14.9]
    ramp = list(np.linspace(9.5, 14.9, 10))
    m = {"sweep_hz": plateau, "ab_hz": 11.6, "ab_10na_hz": 30.0, "ab40_sd_hz": 0.5, "steps_high_hz": 15.0,
         "role_1_hz": [20.0, 20.0], "role_2_hz": [0.0, 0.0]}
    e_plateau = graded_errors(m, s, t)
    e_ramp = graded_errors({**m, "sweep_hz": ramp}, s, t)
    assert abs(e_plateau["sweep_low"]) <= 1 and abs(e_plateau["sweep_high"]) <= 1
    assert e_plateau["steps"] > 0.5 and e_plateau["linearity"] > 0.5
    assert e_ramp["steps"] == 0.0 and e_ramp["linearity"] == 0.0 and e_ramp["sweep_low"] == pytest.approx(0.0)
    assert r_squared(range(10), ramp) == pytest.approx(1.0) and r_squared(range(10), plateau) < 0.99


def test_a_role_acts_only_in_the_papers_direction():
    intact, slower = [10.0, 12.0, 14.0], [10.0, 11.0, 12.5]
    assert role_effect(intact, slower, -1) == pytest.approx(1.5)
    assert role_effect(intact, slower, +1) == pytest.approx(0.0)
    assert role_reading_effect("slower", intact, slower) == pytest.approx(1.5)
    assert role_reading_effect("faster", intact, slower) == pytest.approx(0.0)
    # narrower: the lowest rate faster or the highest slower; a sweep shifted up whole is not narrower
    assert role_reading_effect("narrower", intact, [10.4, 12.0, 13.9]) == pytest.approx(0.4)
    assert role_reading_effect("narrower", intact, [9.0, 13.0, 15.0]) == pytest.approx(-1.0)
    with pytest.raises(ValueError, match="sideways"):
        role_reading_effect("sideways", intact, slower)
    rows = [AblationRow(name, "role", {}, {}, effect_hz=0.5) for name in ROLE_EFFECTS]
    assert roles_act(rows)
    rows[-1] = replace(rows[-1], effect_hz=0.29)    # one role below 0.3 Hz: the set does not count
    assert not roles_act(rows) and not roles_act(rows[:-1])
    assert not roles_act([AblationRow(name, "role", {}, {}, effect_hz=0.5) for name in PAPER_DIRECTIONS])


def test_an_ablation_row_reads_back_what_it_writes():
    """The record's flat keys (f_ref60_hz, ...) are built and parsed in one place, and round-trip."""
    for d in SAVED["ablation"]:
        assert AblationRow.from_json(d).to_json() == d
    assert list(AblationRow.from_json(SAVED["ablation"][1]).frequency_hz) == list(Settings().ablation_rates_hz)


def test_a_run_s_shortfall_moves_before_it_fails():
    """The margin term's unit: 0 at perfect alternation, linear to 1 at the acceptance alternation (0.9), 1 below
    it or when locked, whatever the alternation says."""
    from scpg.analysis.bursts import RhythmCriteria
    from scpg.experiments.calibration.objective import shortfall

    c = RhythmCriteria()
    assert [shortfall({"locked": False, "alternation": a}, c) for a in (1.0, 0.95, 0.9, 0.6)] == pytest.approx(
        [0.0, 0.5, 1.0, 1.0])
    assert shortfall({"locked": True, "alternation": 1.0}, c) == 1.0


def test_the_margin_term_is_the_worst_numeric_shortfall_and_the_fraction_term_is_unchanged():
    """With ``failure_term="margin"`` the failure is the worst of the numerics' mean shortfalls and CPG_AB alone's
    unhealthy fraction; the 40-cell runs no longer count. The saved record's failure (the fraction term) reads
    the same metrics as before."""
    s = Settings.from_dict(SAVED["settings"])
    m = dict(SAVED["fit"]["metrics"])
    assert "sweep_margin" not in m and s.failure_term == "fraction"
    assert score(m, s).failure == pytest.approx(SAVED["fit"]["failure"])
    margin = replace(s, failure_term="margin")
    n = len(s.emulation_rates_hz)
    m.update(sweep_margin=[0.0] * 10, steps_margin=0.02, ab40_healthy=0.0,
             **{"spinnaker-emulated_margin": [0.01] * n, "loihi-emulated_margin": [0.0] * (n - 1) + [0.07]})
    assert score(m, margin).failure == pytest.approx(max(0.07, 1 - m["ab_healthy"], 1 - m["spinnaker_ab_healthy"]))
    assert score(m, margin).graded_error == score(m, s).graded_error
    m["sweep_margin"][3] = 0.4
    assert score(m, margin).failure == pytest.approx(0.4)


def test_an_unknown_failure_term_is_refused_with_the_allowed_ones(tmp_path, capsys):
    from scpg.cli import main
    from scpg.errors import ConfigError

    with pytest.raises(ConfigError, match="failure_term.*'fraction'.*'margin'"):
        Settings(failure_term="worst")
    with pytest.raises(SystemExit):
        main(["calibrate", "--quick", "--failure-term", "worst", "--out", str(tmp_path / "c.json")])
    assert "invalid choice: 'worst'" in capsys.readouterr().err
