"""scpg robot-adaptation: six contenders on a course against the best fixed voltage; the rule, the commands, resume."""

import csv
import json
import shlex
import shutil

import pytest

from scpg.errors import ConfigError
from scpg.robot.studies import adaptation as ad


def s(falls, speed, cot, per_seed=None, falls_sd=0.0, speed_sd=0.0, cot_sd=0.0):
    return {"falls": falls, "falls_per_seed": falls if per_seed is None else per_seed, "falls_sd": falls_sd,
            "path_speed_m_s": speed, "path_speed_sd": speed_sd, "path_cost_of_transport": cot,
            "path_cost_of_transport_sd": cot_sd}


def test_the_verdict_follows_the_rule():
    base = s(10, 0.30, 3.0)
    # falls first: at most 80 % of the baseline's wins, whatever the speed; the mirror loses
    assert ad.verdict(s(8, 0.10, 9.0), base) == "win: falls"
    assert ad.verdict(s(9, 0.60, 1.0), base).startswith("win: cost")     # 90 %: no win on falls, CoT decides
    assert ad.verdict(s(13, 0.60, 1.0), base) == "loss: falls"           # 10 <= 0.8 x 13
    assert ad.verdict(s(12, 0.60, 1.0), base).startswith("win")          # 10 > 0.8 x 12: falls undecided
    # no falls on either side: 0 <= 0.8 x 0 is not fewer
    zero = s(0, 0.30, 3.0)
    assert ad.verdict(s(0, 0.30, 3.0), zero) == "tie"
    # CoT lower at >= 95 % of the speed; speed higher at <= 105 % of the CoT
    assert ad.verdict(s(0, 0.29, 2.5), zero) == "win: cost_of_transport"
    assert ad.verdict(s(0, 0.28, 2.9), zero) == "loss: speed"            # 93 % of the speed: the baseline is faster
    assert ad.verdict(s(0, 0.40, 3.1), zero) == "win: speed"
    assert ad.verdict(s(0, 0.40, 3.2), zero) == "tie"                    # 107 % of the CoT: neither wins
    assert ad.verdict(s(0, 0.20, 3.5), zero) == "loss: cost_of_transport"
    # within the seeds' spread (the larger sd of the two) a difference does not count
    assert ad.verdict(s(0, 0.40, 2.5, speed_sd=0.2, cot_sd=0.6), zero) == "tie"
    assert ad.verdict(s(0, 0.40, 2.5, speed_sd=0.2, cot_sd=0.4), zero) == "win: cost_of_transport"
    assert ad.verdict(zero, s(0, 0.40, 2.5, speed_sd=0.2, cot_sd=0.4)) == "loss: cost_of_transport"
    assert ad.verdict(s(2, 0.3, 3.0, per_seed=1.0, falls_sd=1.0), s(4, 0.3, 3.0, per_seed=2.0, falls_sd=1.0)) == "tie"
    assert ad.verdict(s(2, 0.3, 3.0, per_seed=1.0, falls_sd=0.5), s(4, 0.3, 3.0, per_seed=2.0)) == "win: falls"
    # no CoT (no path): no efficiency verdict
    assert ad.verdict(s(0, 0.3, None), zero) == "tie"


def test_best_of_takes_the_most_wins():
    options = {0.0: s(4, 0.5, 2.0), 2.5: s(1, 0.2, 4.0), 5.0: s(1, 0.3, 4.0)}
    assert ad.best_of(options) == 5.0            # fewest falls, then faster at a CoT within 5 %
    assert ad.best_of({1.0: s(0, 0.3, 3.0), 2.0: s(0, 0.3, 3.0)}) == 1.0      # a tie: the first


def test_segment_voltages_parse_and_check():
    assert ad.parse_segment_voltages("start=5,rough=0.5") == {"start": 5.0, "rough": 0.5}
    assert ad.format_segment_voltages({"start": 5.0, "rough": 0.5}) == "start=5,rough=0.5"
    with pytest.raises(ConfigError):
        ad.parse_segment_voltages("start=6")
    with pytest.raises(ConfigError):
        ad.parse_segment_voltages("start")


ARGS = dict(model="quadruped", course="mixed", seeds=(11,), tune_seeds=(1,), voltages=(0.0, 5.0), duration_s=3.0,
            cma_budget=2)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("adaptation")
    return out, ad.robot_adaptation(out, **ARGS)


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.robot
def test_every_contender_has_a_row_and_a_verdict(study):
    out, report = study
    rows = _rows(out / "verdict.csv")
    assert [r["contender"] for r in rows] == list(ad.CONTENDERS)
    assert list(rows[0]) == ad.csv_columns(report["segments"])
    by = {r["contender"]: r for r in rows}
    assert by["best_fixed"]["verdict"] == "baseline" and by["reflexes"]["verdict_vs_matched"] == "baseline"
    assert by["closed"]["verdict_vs_matched"] == by["closed"]["verdict"]
    assert by["best_fixed"]["verdict_vs_same_voltage"] == "baseline" and by["closed"]["verdict_vs_same_voltage"] == "n/a"
    controls = report["same_voltage_controls"]    # the fixed rhythm alone where a leg feedback chose another voltage
    for m, key in (("reflexes", "reflexes_voltage_v"), ("spiking_legs", "spiking_legs_voltage_v"),
                   ("spiking_load", "spiking_load_voltage_v")):
        v = report[key]
        assert (f"{v:g}" in controls) == (v != report["best_fixed_voltage_v"])
        assert by[m]["verdict_vs_same_voltage"] in {f"{w}: {k}" for w in ("win", "loss")
                                                    for k in ("falls", "speed", "cost_of_transport")} | {"tie"}
    assert report["segments"][:2] == ["start", "rough"]
    for r in rows:                      # a 3 s walk meets the first two segments
        assert r["start_path_speed_m_s"] and r["rough_path_speed_m_s"], r["contender"]
    assert report["best_fixed_voltage_v"] in (0.0, 5.0) and report["reflexes_voltage_v"] in (0.0, 5.0)
    assert set(report["oracle_voltages_v"].values()) <= {0.0, 5.0}
    assert len(report["closed_tuned"]["search"]["tried"]) == 2
    assert json.loads((out / "report.json").read_text()) == report
    assert (out / "adaptation.png").stat().st_size > 1000 and "| closed_tuned |" in (out / "verdict.md").read_text()


@pytest.mark.robot
def test_each_row_s_command_walks_it_again(study, tmp_path):
    from scpg.cli import main as scpg_main

    out, _ = study
    for r in _rows(out / "verdict.csv"):
        argv = shlex.split(r["command"]) + ["--model", "quadruped", "--course", "mixed", "--seed", "11",
                                            "--out", str(tmp_path / r["contender"])]
        if argv[:2] == ["scpg", "robot"]:
            assert scpg_main(argv[1:]) == 0
        else:
            assert argv[:3] == shlex.split(ad.SEGMENT_WALK)
            assert ad.main(argv[3:]) == 0
        summary = json.loads((tmp_path / r["contender"] / "summary.json").read_text())
        assert repr(summary["path_speed_m_s"]) == r["path_speed_m_s"], r["contender"]
        assert ad.incidents(summary)["falls"] == int(r["falls"])


@pytest.mark.robot
def test_a_killed_study_resumes_to_the_same_table(study, tmp_path, monkeypatch):
    out, report = study
    chunks = sorted((out / "chunks").iterdir())
    (tmp_path / "chunks").mkdir()
    shutil.copy(out / "manifest.json", tmp_path / "manifest.json")
    for p in chunks[::2]:                       # killed with half its walks done
        shutil.copy(p, tmp_path / "chunks" / p.name)
    walked = []
    row = ad.walk_row
    monkeypatch.setattr(ad, "walk_row", lambda task: walked.append(task[2]) or row(task))
    again = ad.robot_adaptation(tmp_path, **ARGS)
    assert len(walked) == len(chunks) - len(chunks[::2])         # only the missing walks
    assert again == report
    assert (tmp_path / "verdict.csv").read_text() == (out / "verdict.csv").read_text()


def test_evaluation_seeds_may_not_be_tuning_seeds(tmp_path):
    with pytest.raises(ConfigError, match="also tuning seeds"):
        ad.robot_adaptation(tmp_path, seeds=(1,), tune_seeds=(1,))
