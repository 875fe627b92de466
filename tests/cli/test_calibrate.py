"""``scpg calibrate --quick``: every stage runs, writes its record and figures, and resumes exactly."""

import json
import shutil

import pytest

from scpg.cli import main
from scpg.experiments.calibration import PAPER_DIRECTIONS, SPACE, Settings


def calibrate(tmp_path, capsys, *extra):
    assert main(["calibrate", "--quick", "--scheduler", "inline", "--no-progress",
                 "--out", str(tmp_path / "cal.json"), *extra]) == 0
    capsys.readouterr()
    return json.loads((tmp_path / "cal.json").read_text())


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    """One inline ``--quick`` calibration's folder (about 13 s), which the tests below read or copy."""
    folder = tmp_path_factory.mktemp("quick")
    assert main(["calibrate", "--quick", "--scheduler", "inline", "--no-progress",
                 "--out", str(folder / "cal.json")]) == 0
    return folder


def test_quick_calibration_writes_record_front_and_tables(quick_run):
    tmp_path = quick_run
    rec = json.loads((tmp_path / "cal.json").read_text())
    quick = Settings.quick()
    assert len(rec["trials"]) == quick.trials
    assert [t["leg"] for t in rec["trials"]] == [leg.name for leg in quick.legs
                                                 for _ in range(leg.generations * quick.popsize)]
    assert set(rec["parameters"]) == set(SPACE) | {"delay", "tau_refrac"}
    for name, (lo, hi) in SPACE.items():
        assert lo <= rec["parameters"][name] <= hi
    assert rec["parameters"]["delay"] == quick.delay and rec["parameters"]["tau_refrac"] == quick.tau_refrac
    # the preset comes from the graded leg, never from the 8 Hz leg
    chosen = next(t for t in rec["trials"] if t["trial"] == rec["chosen_trial"])
    assert chosen["leg"] == "graded"
    # The validation ran on held-out seeds only, every condition on all of them.
    assert rec["validation"]["n_seeds"] == len(quick.validation_seeds)
    assert all(c["n"] == len(quick.validation_seeds) for c in rec["validation"]["sweep"].values())
    assert len(rec["validation"]["sweep_steps_hz"]) == len(quick.validation_rates_hz) - 1
    roles = {r["removed"]: r for r in rec["ablation"]}
    assert set(roles) >= {"nothing", "(part) 2 excites A"} | set(PAPER_DIRECTIONS)
    assert all("effect_hz" in roles[name] for name in PAPER_DIRECTIONS)
    assert (tmp_path / "pareto.png").stat().st_size > 20_000
    md = (tmp_path / "calibration.md").read_text()
    assert "held-out seeds" in md and "Ablation" in md and "Pareto front" in md and "R²" in md


def test_a_killed_calibration_resumes_to_the_same_record(quick_run, tmp_path, capsys):
    shutil.copytree(quick_run, tmp_path, dirs_exist_ok=True)
    first = json.loads((tmp_path / "cal.json").read_text())
    chunks = sorted((tmp_path / "cal.work" / "chunks").glob("*gen*.json"))
    assert len(chunks) == Settings.quick().trials // Settings.quick().chunk_candidates
    for path in chunks[len(chunks) // 2:]:   # as if killed half way
        path.unlink()
    (tmp_path / "cal.json").unlink()
    again = calibrate(tmp_path, capsys)
    assert again == first


def test_trials_emulation_rates_and_the_failure_term_reach_the_search(tmp_path, capsys):
    rec = calibrate(tmp_path, capsys, "--trials", "5", "--emulation-rates", "0:90:90",   # two generations of 4
                    "--failure-term", "margin")
    assert sum(t["leg"] == "graded" for t in rec["trials"]) == 8
    assert rec["settings"]["emulation_rates_hz"] == [0.0, 90.0] != list(Settings.quick().emulation_rates_hz)
    m = rec["fit"]["metrics"]
    for name in ("spinnaker-emulated", "loihi-emulated"):     # the chosen trial was scored at both rates
        assert len(m[f"{name}_healthy"]) == len(m[f"{name}_hz"]) == len(m[f"{name}_margin"]) == 2
    assert rec["settings"]["failure_term"] == "margin" and len(m["sweep_margin"]) == len(m["sweep_hz"])
    worst = max(m["sweep_margin"] + [m["steps_margin"], 1 - m["ab_healthy"], 1 - m["spinnaker_ab_healthy"]]
                + m["spinnaker-emulated_margin"] + m["loihi-emulated_margin"])
    assert rec["fit"]["failure"] == pytest.approx(worst)


@pytest.mark.parametrize("bad, words", [("", "emulation_rates = '' has an empty item"),
                                        ("0,abc", "emulation_rates = '0,abc' is not allowed"),
                                        ("-5", "emulation_rates"), ("20,20", "names 20 twice"),
                                        ("0:40:0", "emulation_rates step"), ("5000", "1000")])
def test_bad_emulation_rates_are_refused_before_any_trial(tmp_path, capsys, bad, words):
    assert main(["calibrate", "--quick", "--emulation-rates", bad, "--out", str(tmp_path / "c.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert not (tmp_path / "c.json").exists() and not (tmp_path / "c.work").exists()


def test_bad_trials_is_refused(tmp_path, capsys):
    assert main(["calibrate", "--quick", "--trials", "0", "--out", str(tmp_path / "c.json")]) == 2
    err = capsys.readouterr().err
    assert "trials" in err and "0" in err


def test_start_takes_a_preset_or_a_record_and_refuses_anything_else(tmp_path, capsys):
    from scpg.experiments.calibration import start_point
    from scpg.model.presets import calibrated_parameters

    v2 = dict(start_point("paper-v2"))
    assert v2["w_b_2"] == calibrated_parameters("paper-v2")["w_b_2"]
    assert v2["w_2_a"] == SPACE["w_2_a"][0]                 # 0.0042 nA, clipped into the space
    (tmp_path / "rec.json").write_text(json.dumps({"parameters": {**v2, "w_cross": 1.5}}))
    assert dict(start_point(str(tmp_path / "rec.json")))["w_cross"] == 1.5
    assert dict(start_point("paper-v3"))["w_cross"] == SPACE["w_cross"][0]   # 0.5849 nA, under the 0.8 nA bound
    (tmp_path / "bad.json").write_text(json.dumps({"parameters": {"w_cross": 0.5}}))
    (tmp_path / "abc.json").write_text(json.dumps({"parameters": "abc"}))
    (tmp_path / "deep.json").write_text('{"parameters": ' + "[" * 100_000 + "]" * 100_000 + "}")
    for bad, words in (("nowhere.json", "neither a preset"), (str(tmp_path / "bad.json"), "no number for"),
                       (str(tmp_path / "abc.json"), "its parameters = 'abc' is not a table"),
                       (str(tmp_path / "deep.json"), "(RecursionError)")):
        assert main(["calibrate", "--quick", "--start", bad, "--out", str(tmp_path / "c.json")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err


def test_on_a_dask_cluster_the_record_is_the_inline_one(quick_run, tmp_path, capsys):
    inline = json.loads((quick_run / "cal.json").read_text())
    assert main(["calibrate", "--quick", "--scheduler", "local", "--workers", "2", "--no-progress",
                 "--out", str(tmp_path / "dask" / "cal.json")]) == 0
    capsys.readouterr()
    assert json.loads((tmp_path / "dask" / "cal.json").read_text()) == inline
