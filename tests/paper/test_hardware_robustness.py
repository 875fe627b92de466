"""``python -m scpg.experiments.robustness``: every numeric, mismatch and every role, measured and judged.

A small study (3 seeds, two Ref rates, 1.5 s) on the ``paper-v3`` preset: the record's numbers are the
spikes' (each condition has one row per seed), the checks follow from them, and a killed study resumes to
the same record. The committed full study is docs/results/robustness/.
"""

import json

import pytest

from scpg.experiments.calibration.objective import ROLE_EFFECTS, ROLES
from scpg.experiments.robustness import NUMERICS, RobustnessSettings, checks, main, measure_robustness, report
from scpg.model.presets import calibrated_parameters

pytestmark = pytest.mark.paper

SMALL = RobustnessSettings(seeds=(70_000, 70_001, 70_002), rates_hz=(0.0, 180.0), duration_ms=1500.0,
                           role_seeds=(71_000, 71_001), role_rates_hz=(0.0, 180.0), chunk_seeds=2)


@pytest.fixture(scope="module")
def record(tmp_path_factory):
    out = tmp_path_factory.mktemp("robustness")
    return measure_robustness(calibrated_parameters("paper-v3"), SMALL, out, scheduler="inline", progress=False), out


def test_every_numeric_rate_and_role_is_measured_on_every_seed(record):
    rec, _ = record
    assert set(rec["numerics"]) == set(NUMERICS) and set(rec["cpg_ab"]) == set(NUMERICS)
    for sweep in list(rec["numerics"].values()) + [rec["mismatch"]]:
        assert list(sweep) == ["0", "180"] and all(c["n"] == 3 for c in sweep.values())
    assert {r["removed"] for r in rec["roles"]} == set(ROLES) == set(ROLE_EFFECTS)
    # the rhythm rises with Ref on every numeric (paper-v3 goes from ~9.6 to ~15 Hz)
    for sweep in rec["numerics"].values():
        assert sweep["180"]["mean_hz"] > sweep["0"]["mean_hz"] + 3.0


def test_mismatch_speeds_the_old_preset_up(record):
    """paper-v3's A and B sit 0.4 mV above threshold: +-10 % on I_st and the threshold makes the cells that
    gain fire sooner, and the rhythm at Ref 0 runs several Hz faster (4 Hz on 200 seeds; 3 here)."""
    rec, _ = record
    assert rec["mismatch"]["0"]["mean_hz"] > rec["numerics"]["native"]["0"]["mean_hz"] + 2.0


def test_the_checks_are_read_off_the_record(record):
    rec, _ = record
    got = checks(rec, SMALL)
    ab = rec["cpg_ab"]["spinnaker-emulated"]["mean_hz"]
    assert got["spinnaker-emulated: CPG_AB alone in 10.5-13 Hz"] == (10.5 <= ab <= 13.0)
    b2 = next(r for r in rec["roles"] if r["removed"] == "B inhibits 2")
    assert got["role 'B inhibits 2' acts (faster, >= 0.3)"] == (max(b2["delta_hz"].values()) >= 0.3)
    md = report(rec, SMALL, "paper-v3")
    assert "| check | met |" in md and "spinnaker-emulated" in md and "B inhibits 2" in md


def test_a_killed_study_resumes_to_the_same_record(record, tmp_path, capsys):
    rec, out = record
    chunks = sorted((out / "chunks").glob("*.json"))
    for path in chunks[::3]:
        path.unlink()
    assert measure_robustness(calibrated_parameters("paper-v3"), SMALL, out, scheduler="inline",
                              progress=False) == rec


def test_the_command_refuses_an_unknown_preset_by_name(tmp_path, capsys):
    assert main(["--preset", "paper-v9", "--out", str(tmp_path / "r"), "--scheduler", "inline"]) == 2
    err = capsys.readouterr().err
    assert "paper-v9" in err and "paper-v3" in err
    assert not (tmp_path / "r" / "robustness.json").exists()


def test_the_record_is_json(record):
    rec, _ = record
    assert json.loads(json.dumps(rec)) == rec
