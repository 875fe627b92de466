"""A robot nobody here wrote: its own MJCF (mirrored right legs, its own names, a body not called torso) and a spec
made from ``scpg.robot``'s public names alone, registered as a plug-in would be. ``robot-check`` reads its joint
signs, it walks with them, and every broken promise of the MJCF contract is one line that names what broke."""

from __future__ import annotations

import importlib.metadata as md
import json
import re
from dataclasses import replace
from pathlib import Path

import pytest

from scpg.errors import ConfigError

pytest.importorskip("mujoco")
pytestmark = pytest.mark.robot

XML = Path(__file__).parent / "fixtures" / "mirrored_walker.xml"
LEGS = ("LF", "RF", "LH", "RH")


def make_spec(signs: dict[str, tuple[float, float]] | None = None, **changes):
    """The outside robot's spec, written as docs/robots.md's "Adding a robot" shows (public names only)."""
    from scpg.robot import ActuatorLimits, GaitParameters, Leg, LegIK, RobotSpec

    signs = signs or {leg: (1.0, 1.0) for leg in LEGS}
    legs = tuple(Leg(n, f"{n.lower()}_hip_pitch", f"{n.lower()}_knee", f"{n.lower()}_toe",
                     hip_direction=signs[n][0], lift_direction=signs[n][1]) for n in LEGS)
    spec = RobotSpec("mirrored-walker", "trot", legs,
                     GaitParameters(leg_ik=LegIK(0.16, 0.16, 0.27, 0.045, 0.06)),
                     kp=15.0, kd=0.5, time_scale=1.65, timestep_s=0.002, frame_skip=5, min_height_m=0.12,
                     body="chassis", feedforward=(0.3, 0.15), load_acceptance=(0.5, 0.4), model_file=str(XML),
                     actuators=ActuatorLimits(2.7, 84.0, "as the Solo-8 module"), notes="tests/robot/fixtures")
    return replace(spec, **changes) if changes else spec


#: The spec its builder would write after reading ``scpg robot-check`` (set by the test that reads it).
SPEC = make_spec({"LF": (1.0, 1.0), "LH": (1.0, 1.0), "RF": (-1.0, -1.0), "RH": (-1.0, -1.0)})


def register_as_plugin(monkeypatch) -> None:
    """``mirrored-walker`` (this module's ``SPEC``, read when loaded) in the ``scpg.robots`` entry-point group, as
    an installed package's would be."""
    from scpg.robot import specs

    real = md.entry_points
    ep = md.EntryPoint("mirrored-walker", f"{__name__}:SPEC", specs.ENTRY_POINT_GROUP)
    monkeypatch.setattr(md, "entry_points", lambda **kw: list(real(**kw)) + [ep]
                        if kw.get("group") == specs.ENTRY_POINT_GROUP else real(**kw))
    specs.clear_cache()


@pytest.fixture
def plugin(monkeypatch):
    from scpg.robot import specs

    register_as_plugin(monkeypatch)
    yield
    monkeypatch.undo()
    specs.clear_cache()


def test_robot_check_reads_the_mirrored_legs_signs():
    """Naive signs (+1 everywhere): robot-check measures the right legs as mirrored and says so, per leg."""
    from scpg.robot.simulation.contract import format_report, robot_check

    r = robot_check(make_spec(), stand=False)
    got = {row["leg"]: (row["hip_direction"], row["lift_direction"]) for row in r["legs"]}
    assert got == {"LF": (1.0, 1.0), "RF": (-1.0, -1.0), "LH": (1.0, 1.0), "RH": (-1.0, -1.0)}
    assert not r["signs_agree"]
    # Where a foot goes: the left hip swings it forward, the right one back, by the leg's 0.32 m per rad.
    rows = {row["leg"]: row for row in r["legs"]}
    assert rows["LF"]["hip_forward_m_per_rad"] == pytest.approx(0.32, abs=0.01)
    assert rows["RF"]["hip_forward_m_per_rad"] == pytest.approx(-0.32, abs=0.01)
    text = format_report(r)
    assert text.count("<- the spec says") == 2 and "set the marked legs" in text
    assert robot_check(SPEC, stand=False)["signs_agree"]


def test_with_the_signs_robot_check_gave_it_walks_5_s_without_a_fall(plugin, tmp_path):
    from scpg.cli import main
    from scpg.robot import WalkConfig, summarize_walk, walk

    w = walk(WalkConfig(model="mirrored-walker", duration_s=5.0, seed=4))
    s = summarize_walk(w)
    # As a roboticist judges it: it stays up, moves forward (its own body, "chassis", is the one tracked),
    # every foot clears 2 cm and steps, and the rhythm runs.
    assert s["falls"] == 0 and s["distance_m"] > 0.5
    legs = s["gait_quality"]["legs"]
    assert all(q["clearance_m"] > 0.02 and q["steps"] >= 8 for q in legs.values()), legs
    assert 8.0 < s["cpg_frequency_hz"] < 16.0
    # robot-check from the command line: a plug-in robot, its stand, its report as JSON.
    assert main(["robot-check", "--model", "mirrored-walker", "--json"]) == 0


def test_robot_check_from_the_command_line(plugin, capsys):
    from scpg.cli import main

    assert main(["robot-check", "--model", "mirrored-walker"]) == 0
    out = capsys.readouterr().out
    assert "signs: the spec's agree with the model" in out and "no fall" in out
    assert "4 of 4 feet on the floor" in out
    assert main(["robot-check", "--model", "mirrored-walker", "--no-stand", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["signs_agree"] and "stand" not in report


@pytest.mark.parametrize("name", ["quadruped", "hexapod", "biped", "ant"])
def test_robot_check_reads_the_builtin_robots_signs(name):
    """The project's robots' signs were set by hand and walk: robot-check measures the same ones."""
    from scpg.robot import robot_check, robot_spec

    r = robot_check(robot_spec(name), stand=False)
    assert r["signs_agree"], [row for row in r["legs"] if not row["agrees"]]


def _broken_xml(tmp_path, old: str, new: str) -> str:
    text = XML.read_text()
    assert old in text
    path = tmp_path / "broken.xml"
    path.write_text(text.replace(old, new))
    return str(path)


def one_line(exc) -> str:
    text = str(exc.value)
    assert "\n" not in text
    return text


def test_each_broken_promise_of_the_contract_is_one_line_naming_it(tmp_path):
    from scpg.robot.simulation.contract import check_contract, load_model

    def refusal(spec) -> str:
        with pytest.raises(ConfigError) as exc:
            check_contract(spec, load_model(spec))
        return one_line(exc)

    spec = make_spec()
    wrong_joint = replace(spec, legs=(replace(spec.legs[0], hip_joint="lf_hip"),) + spec.legs[1:])
    assert re.search(r"joint = 'lf_hip' is not a joint of the model; allowed: 'lf_hip_pitch', 'lf_knee'",
                     refusal(wrong_joint))
    wrong_foot = replace(spec, legs=spec.legs[:1] + (replace(spec.legs[1], foot_geom="rf_foot"),) + spec.legs[2:])
    assert "foot_geom = 'rf_foot' (leg RF) is not a geom of the model" in refusal(wrong_foot)
    assert "body = 'torso' is not a body of the model; allowed: e.g. 'chassis'" in refusal(replace(spec, body="torso"))
    tendon = _broken_xml(tmp_path, '<motor joint="lf_knee"/>', '<motor tendon="lf_knee_tendon"/>')
    text = Path(tendon).read_text().replace("<actuator>", '<tendon><fixed name="lf_knee_tendon"><joint joint="lf_knee" '
                                           'coef="1"/></fixed></tendon>\n  <actuator>')
    Path(tendon).write_text(text)
    msg = refusal(replace(spec, model_file=tendon))
    assert "joint = 'lf_knee' is driven by 0 joint actuators" in msg and "tendon" in msg
    assert "exactly one <motor joint=\"lf_knee\"/>" in msg
    no_floor = _broken_xml(tmp_path, 'name="floor"', 'name="ground"')
    assert "no geom named 'floor'" in refusal(replace(spec, model_file=no_floor))
    missing = replace(spec, model_file=str(tmp_path / "nowhere.xml"))
    with pytest.raises(ConfigError) as exc:
        load_model(missing)
    assert f"model_file = '{tmp_path / 'nowhere.xml'}' does not exist" in one_line(exc)


def test_a_broken_plugin_spec_is_one_line_at_the_command_line(monkeypatch, capsys, tmp_path):
    """``scpg robot`` with a spec naming a joint the MJCF lacks: exit 2, one line naming the joint."""
    import sys

    from scpg.cli import main
    from scpg.robot import specs

    module = sys.modules[__name__]
    monkeypatch.setattr(module, "SPEC", replace(SPEC, legs=(replace(SPEC.legs[0], lift_joint="lf_kne"),)
                                                + SPEC.legs[1:]))
    register_as_plugin(monkeypatch)
    try:
        assert main(["robot", "--model", "mirrored-walker", "--duration-s", "0.5", "--no-video",
                     "--out", str(tmp_path / "w")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "joint = 'lf_kne' is not a joint of the model" in err[0], err
        assert main(["robot-check", "--model", "mirrored-walker", "--no-stand"]) == 2
    finally:
        monkeypatch.undo()
        specs.clear_cache()


def test_the_targets_study_takes_a_robot_of_ones_own(plugin):
    """No hard-coded robot list: a plug-in robot gets the project's default targets from its spec, and is judged."""
    from scpg.robot.studies.targets import targets_for, walk_quality

    assert targets_for("mirrored-walker") == {"duty_min": 0.5, "duty_max": 0.75, "clearance_m": 0.02,
                                              "slip_fraction": 0.10}
    row = walk_quality("mirrored-walker", seed=5, duration_s=4.0)
    assert row["falls"] == 0 and row["clearance_min_m"] > 0.02 and set(row["checks"]) >= {"duty_min", "slip"}
    with pytest.raises(ConfigError, match="model = 'dog' is not allowed; allowed: 'quadruped'"):
        targets_for("dog")
