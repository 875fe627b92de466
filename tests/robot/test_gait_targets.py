"""The gait targets on seeds the tuning never saw: every leg loaded 0.5-0.75 of the time, every foot
lifting 2 cm, slip under 10 %, no stall, no fall (docs/robots.md; ``python -m scpg.robot.studies.targets``)."""

import pytest

from scpg.errors import ConfigError
from scpg.robot.studies.targets import _seeds, check_targets, markdown, walk_quality

pytestmark = pytest.mark.robot

#: Fresh seeds: the gains were tuned on 1-15 and the committed report uses 31-60.
SEEDS = (61, 62, 63)


@pytest.mark.parametrize("model", ["quadruped", "hexapod", "biped"])
def test_each_robot_meets_the_gait_targets_on_unseen_seeds(model):
    for seed in SEEDS:
        r = walk_quality(model, seed)
        assert r["meets_targets"], r          # every check, named in r["checks"]
        assert r["duty_min"] >= 0.5 and r["clearance_min_m"] >= 0.02 and r["slip_fraction"] < 0.10


def test_the_ant_misses_them_and_the_report_says_so():
    # Ant-v5's sprawled legs hop: the worst leg is loaded under a third of the time (measured 0.17-0.19)
    report = check_targets(["ant", "hexapod"], (61, 62), duration_s=6.0, workers=2)
    ant, hexapod = report["models"]["ant"], report["models"]["hexapod"]
    assert ant["fraction_meeting"] == 0.0 and ant["failed_seeds"] == [61, 62]
    assert ant["worst"]["duty_min"]["duty_min"] < 0.35
    assert hexapod["fraction_meeting"] == 1.0
    table = markdown(report)
    assert "| ant | 0% |" in table and "| hexapod | 100% |" in table


def test_a_study_of_walks_resumes_from_its_chunks_without_walking_again(tmp_path, monkeypatch):
    """Each walk is a chunk as it ends (the study runner): a rerun into the same folder reads them back whole."""
    from scpg.robot.studies import targets

    first = check_targets(["biped"], (61,), duration_s=1.0, out=tmp_path, scheduler="inline")
    assert len(list((tmp_path / "chunks").glob("*.json"))) == 1

    def refused(*args):
        raise AssertionError("walked again")

    monkeypatch.setattr(targets, "walk_quality", refused)
    assert check_targets(["biped"], (61,), duration_s=1.0, out=tmp_path, scheduler="inline") == first
    with pytest.raises(AssertionError, match="walked again"):     # another seed is a walk of its own
        check_targets(["biped"], (61, 62), duration_s=1.0, out=tmp_path / "other", scheduler="inline")


def test_seed_lists_are_checked():
    assert _seeds("3-5") == [3, 4, 5] and _seeds("7,9") == [7, 9]
    with pytest.raises(ConfigError, match="seeds = 'x-y'"):
        _seeds("x-y")


@pytest.mark.parametrize("model", ["quadruped", "hexapod", "biped"])
def test_every_offered_gait_walks_as_offered(model):
    from scpg.robot.specs import robot_spec

    # clearance >= 2 cm, each leg's lift-off within 0.05 cycle of its offset, drift < 10 deg per 10 s, no fall
    # (measured at seed 61: order 0.008-0.017 cycle, drift 0-5.9 deg, clearance 2.6-5.0 cm)
    for gait in robot_spec(model).gait_names:
        r = walk_quality(model, 64, gait=gait)
        assert r["walks_as_offered"], r


@pytest.mark.parametrize("model,speed", [("quadruped", 0.5), ("quadruped", 1.5), ("hexapod", 0.5),
                                         ("hexapod", 1.5), ("biped", 0.5), ("biped", 1.25)])
def test_the_gait_targets_hold_from_half_to_one_and_a_half_speed(model, speed):
    r = walk_quality(model, 64, speed=speed)
    assert r["meets_targets"] and r["walks_as_offered"], r


def test_gaits_a_robot_does_not_walk_are_not_offered():
    from scpg.robot.config import WalkConfig

    with pytest.raises(ConfigError, match="gait \\(of the hexapod\\) = 'wave' is not allowed; allowed: 'tripod'"):
        WalkConfig(model="hexapod", gait="wave")
    with pytest.raises(ConfigError, match="gait \\(of the quadruped\\) = 'bound' is not allowed"):
        WalkConfig(model="quadruped", gait="bound")
    with pytest.raises(ConfigError, match="speed \\(of the biped\\) = 1.5 is out of range"):
        WalkConfig(model="biped", speed=1.5)
    with pytest.raises(ConfigError, match="commands speed \\(of the biped\\) = -1.4"):
        WalkConfig(model="biped", commands="2:speed=-1.4")



#: The labels :func:`_row` was called with (inline scheduler: this process).
CALLS: list = []


def _row(label):
    CALLS.append(label)
    return {"label": label}


def test_rows_made_with_other_gait_measures_are_not_read_back(tmp_path, monkeypatch):
    """A study's chunks are read back only while the gait measures are the ones that made them: under a new
    ``QUALITY_VERSION`` (or another ``paper`` network) the folder is refused, naming both, and a new one walks
    every job again."""
    import scpg.robot.simulation.gait_quality as gq
    from scpg.errors import ConfigError
    from scpg.robot.studies.targets import walk_all

    CALLS.clear()
    jobs = [("a",), ("b",)]
    assert walk_all("t", _row, jobs, tmp_path, scheduler="inline") == [{"label": "a"}, {"label": "b"}]
    walk_all("t", _row, jobs, tmp_path, scheduler="inline")
    assert CALLS == ["a", "b"]                           # resumed: nothing walked again
    monkeypatch.setattr(gq, "QUALITY_VERSION", gq.QUALITY_VERSION + 1)
    with pytest.raises(ConfigError, match="written by a different configuration"):
        walk_all("t", _row, jobs, tmp_path, scheduler="inline")
    walk_all("t", _row, jobs, tmp_path / "new", scheduler="inline")
    assert CALLS == ["a", "b", "a", "b"]
