"""``scpg calibrate --quick``: every stage runs, writes its record and figures, and resumes exactly."""

import json

from scpg.cli import main
from scpg.experiments.calibration import SPACE, Settings


def calibrate(tmp_path, capsys):
    assert main(["calibrate", "--quick", "--scheduler", "inline", "--no-progress",
                 "--out", str(tmp_path / "cal.json")]) == 0
    capsys.readouterr()
    return json.loads((tmp_path / "cal.json").read_text())


def test_quick_calibration_writes_record_front_and_tables(tmp_path, capsys):
    rec = calibrate(tmp_path, capsys)
    quick = Settings.quick()
    assert len(rec["trials"]) == quick.trials + quick.refine_trials
    assert {t["phase"] for t in rec["trials"]} == {"nsga-ii", "cma-es"}
    assert set(rec["parameters"]) == set(SPACE)
    for name, (lo, hi, _) in SPACE.items():
        assert lo <= rec["parameters"][name] <= hi
    assert rec["chosen_trial"] in [t["trial"] for t in rec["trials"]]
    # The validation ran on held-out seeds only, every condition on all of them.
    assert rec["validation"]["n_seeds"] == len(quick.validation_seeds)
    assert all(c["n"] == len(quick.validation_seeds) for c in rec["validation"]["sweep"].values())
    assert {r["removed"] for r in rec["ablation"]} >= {"nothing", "2 excites CPG_AB", "(part) 2 excites A", "Ref inhibits 1"}
    assert (tmp_path / "pareto.png").stat().st_size > 20_000
    md = (tmp_path / "calibration.md").read_text()
    assert "held-out seeds" in md and "Ablation" in md


def test_a_killed_calibration_resumes_to_the_same_record(tmp_path, capsys):
    first = calibrate(tmp_path, capsys)
    chunks = sorted((tmp_path / "cal.work" / "chunks").glob("trial-*.json"))
    assert len(chunks) == len(first["trials"])
    for path in chunks[len(chunks) // 2:]:   # as if killed half way
        path.unlink()
    (tmp_path / "cal.json").unlink()
    again = calibrate(tmp_path, capsys)
    assert again == first


def test_bad_trials_is_refused(tmp_path, capsys):
    assert main(["calibrate", "--quick", "--trials", "0", "--out", str(tmp_path / "c.json")]) == 2
    err = capsys.readouterr().err
    assert "trials" in err and "0" in err
