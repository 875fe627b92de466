"""``--course``: a floor that changes along the path (laid out in the robot's strides) and a load that changes in
time; the summary's per-segment record, and a robot that leaves the course."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from scpg.errors import ConfigError
from scpg.robot.compose import COURSE_STRIDE_M, COURSES, World, course_layout
from scpg.robot.config import WalkConfig

PROJECT_ROBOTS = ("quadruped", "hexapod", "biped")


@pytest.mark.parametrize("model", PROJECT_ROBOTS)
def test_the_mixed_course_is_laid_out_in_the_robots_strides(model):
    layout = course_layout("mixed", model)
    stride = COURSE_STRIDE_M[model]
    names = [s["name"] for s in layout.segments]
    assert names == ["start", "rough", "ramp_up", "plateau", "ramp_down", "low_friction", "end"]
    for s, t in zip(layout.segments, layout.segments[1:]):
        assert t["x0_m"] == pytest.approx(s["x1_m"]) and t["z0_m"] == pytest.approx(s["z1_m"])
    for s in layout.segments:
        assert s["length_m"] == pytest.approx(s["strides"] * stride)
    seg = dict(zip(names, layout.segments))
    assert seg["rough"]["roughness_m"] == 0.02 and seg["low_friction"]["friction"] == 0.3
    rise = seg["ramp_up"]["length_m"] * math.tan(math.radians(10.0))
    assert seg["plateau"]["z0_m"] == pytest.approx(rise) and seg["end"]["z0_m"] == pytest.approx(0.0)
    assert layout.height_m(seg["ramp_up"]["x0_m"] + seg["ramp_up"]["length_m"] / 2) == pytest.approx(rise / 2)
    assert layout.end_m == pytest.approx(COURSES["mixed"].length_strides * stride)
    # the flat control: the same stretches, every one flat at z = 0
    control = course_layout("flat", model)
    assert [s["x1_m"] for s in control.segments] == [s["x1_m"] for s in layout.segments]
    assert {s["floor"] for s in control.segments} == {"flat"} and control.height_m(seg["plateau"]["x0_m"]) == 0.0


def test_a_course_is_checked_by_the_world_and_the_plan():
    with pytest.raises(ConfigError, match=r"^course = 'hills' is not allowed; allowed: 'mixed', 'flat'$"):
        World(course="hills")
    with pytest.raises(ConfigError, match="course = 'mixed' lays its own floor, so roughness_m = 0.01"):
        WalkConfig(course="mixed", roughness_m=0.01)
    plan = WalkConfig(model="hexapod", course="mixed", seed=4).plan(build_network=False)
    assert plan.world.course == "mixed" and plan.world.seed == 4
    assert World().course is None


def test_the_help_lists_the_courses(capsys):
    from scpg.cli import main

    with pytest.raises(SystemExit):
        main(["robot", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--course NAME" in text
    for name in COURSES:
        assert f"{name} (" in text


def test_the_floor_is_the_layout_drawn_from_the_seed():
    mujoco = pytest.importorskip("mujoco")
    from scpg.robot.simulation.models import COURSE_PIT_M, course_floor_xml, course_heights
    from scpg.robot.specs import robot_spec

    layout = course_layout("mixed", "hexapod")
    x, y, z = course_heights(layout, seed=3)
    seg = {s["name"]: s for s in layout.segments}
    core = (x > seg["rough"]["x0_m"] + layout.stride_m) & (x < seg["rough"]["x1_m"] - layout.stride_m)
    assert z[:, core].std() == pytest.approx(0.02, rel=0.15)
    flat = (x < seg["start"]["x1_m"]) | ((x > seg["plateau"]["x0_m"]) & (x < seg["plateau"]["x1_m"]))
    assert np.array_equal(z[:, flat], np.broadcast_to(layout.height_m(x[flat]), z[:, flat].shape))
    assert np.array_equal(z, course_heights(layout, seed=3)[2])            # deterministic from the seed
    assert not np.array_equal(z, course_heights(layout, seed=4)[2])
    m = mujoco.MjModel.from_xml_string(course_floor_xml(robot_spec("hexapod").model_path(), layout, 3))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    geom = np.zeros(1, np.int32)
    for col in np.flatnonzero(core)[::40]:          # the compiled height field is the grid (rows along y)
        for row in (5, 20, 40):
            dist = mujoco.mj_ray(m, d, np.array([x[col], y[row], 2.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geom)
            assert 2.0 - dist == pytest.approx(z[row, col], abs=1e-5)
    ice = seg["low_friction"]
    dist = mujoco.mj_ray(m, d, np.array([(ice["x0_m"] + ice["x1_m"]) / 2, 0.1, 2.0]), np.array([0.0, 0.0, -1.0]),
                         None, 1, -1, geom)
    patch = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "course_friction_0")
    assert geom[0] == patch and 2.0 - dist == pytest.approx(0.0, abs=1e-6)   # the patch, flush over its pit
    assert m.geom_friction[patch, 0] == pytest.approx(0.3) and m.geom_priority[patch] == 1
    assert z[:, (x > ice["x0_m"] + 0.1) & (x < ice["x1_m"] - 0.1)].max() == pytest.approx(-COURSE_PIT_M)


def _course_walk(model: str, duration_s: float, **fields):
    from scpg.robot.simulation.measures import summarize_walk
    from scpg.robot.simulation.run import walk

    w = walk(WalkConfig(model=model, duration_s=duration_s, seed=1, course="mixed", **fields))
    return w, summarize_walk(w)


def test_a_course_walk_reports_each_segment_and_the_load_the_dynamics_see():
    """6 s of the hexapod (it carries twice its mass without a fall): the load is on from 2 to 4 s."""
    pytest.importorskip("mujoco")
    w, s = _course_walk("hexapod", 6.0)
    c = s["course"]
    assert c["name"] == "mixed" and c["left_by"] is None and c["heading_deg"] == 0.0
    assert c["load"]["on_s"] == pytest.approx(2.0) and c["load"]["off_s"] == pytest.approx(4.0)
    start, rough = c["segments"][:2]
    assert start["reached"] and rough["reached"] and not c["segments"][-1]["reached"]
    assert start["finished"] and start["t_out_s"] == pytest.approx(rough["t_in_s"])
    for key in ("time_s", "falls", "ground_falls", "path_speed_m_s", "path_cost_of_transport", "slip_fraction",
                "lowest_clearance_m", "cpg_frequency_hz"):
        assert start[key] is not None and rough[key] is not None, key
    assert 0.05 < rough["path_speed_m_s"] < start["path_speed_m_s"] < 0.4 and 9.0 < rough["cpg_frequency_hz"] < 14.0
    assert 0.005 < rough["lowest_clearance_m"] < 0.1
    reached = [e for e in c["segments"] if e["reached"]]
    assert sum(e["time_s"] for e in reached) == pytest.approx(s["duration_s"], abs=0.02)
    before, loaded, after = c["load_phases"]
    body = w.mass_kg                               # the load is off again at the end
    assert loaded["mass_kg"] == pytest.approx(2 * body, rel=1e-9)
    assert before["mass_kg"] == pytest.approx(body, rel=1e-9) and after["mass_kg"] == pytest.approx(body, rel=1e-9)
    # MuJoCo sees the load: the feet carry twice the robot's weight while it is on, and its weight after
    weight = body * 9.81
    assert loaded["mean_total_foot_force_n"] == pytest.approx(2 * weight, rel=0.1)
    assert before["mean_total_foot_force_n"] == pytest.approx(weight, rel=0.1)
    assert after["mean_total_foot_force_n"] == pytest.approx(weight, rel=0.1)
    assert loaded["mean_fsr_voltage_v"] > before["mean_fsr_voltage_v"] + 0.3


def test_a_walk_without_a_course_has_none_and_keeps_its_floor():
    pytest.importorskip("mujoco")
    from scpg.robot.simulation.measures import summarize_walk
    from scpg.robot.simulation.run import walk

    w = walk(WalkConfig(model="hexapod", duration_s=1.0, seed=1))
    s = summarize_walk(w)
    assert s["course"] is None and w.course is None and len(w.ground["xyz_m"]) == 100


def test_a_robot_that_leaves_the_side_stops_with_a_record():
    pytest.importorskip("mujoco")
    with pytest.warns(UserWarning, match="left it by its side"):
        w, s = _course_walk("quadruped", 8.0, heading_deg=90.0)
    c = s["course"]
    assert c["left_by"] == "side" and c["left_at_s"] < 8.0 and not c["completed"]
    assert s["duration_s"] == pytest.approx(c["left_at_s"])
    assert abs(w.ground["xyz_m"][-1, 1]) > COURSES["mixed"].half_width_m
    n = len(w.traces["t_s"])
    assert all(len(v) == n for v in w.traces.values()) and len(w.state["qpos"]) == n
    assert c["load"]["on_s"] is None or c["left_at_s"] > c["load"]["on_s"]


def test_a_robot_walking_backwards_leaves_by_the_back():
    pytest.importorskip("mujoco")
    with pytest.warns(UserWarning, match="left it by its back"):
        _, s = _course_walk("hexapod", 12.0, speed=-1.5)
    c = s["course"]
    assert c["left_by"] == "back" and c["heading_deg"] is None and c["segments"][0]["reached"]


def test_past_the_end_is_the_end():
    layout = course_layout("mixed", "biped")
    assert layout.left_by(layout.end_m + 0.01, 0.0) == "end"
    assert layout.left_by(layout.end_m - 0.01, 0.0) is None
    assert layout.left_by(1.0, 1.01) == "side" and layout.left_by(-0.71, 0.0) == "back"


def test_a_robot_that_falls_on_a_course_is_put_back_where_it_fell():
    """Off a course the robot is put back at the start (every committed result); on one, where it fell, over the
    floor there (2 x its mass from the start makes the quadruped fall within 3 s)."""
    pytest.importorskip("mujoco")
    from scpg.robot.simulation.run import walk

    heavy = dict(model="quadruped", duration_s=3.0, seed=1, payload_kg=4.88)
    plain = walk(WalkConfig(**heavy))
    on = walk(replace(WalkConfig(**heavy), course="flat"))
    assert plain.fall_steps and on.fall_steps
    k = plain.fall_steps[0]
    assert plain.ground["xyz_m"][k, 0] > 0.3 and abs(plain.ground["xyz_m"][k + 1, 0]) < 0.05
    k = on.fall_steps[0]
    assert on.ground["xyz_m"][k, 0] > 0.3
    assert on.ground["xyz_m"][k + 1, 0] == pytest.approx(on.ground["xyz_m"][k, 0], abs=0.05)


def test_the_fall_rule_on_a_course_measures_the_height_over_its_floor():
    mujoco = pytest.importorskip("mujoco")
    from scpg.robot.simulation.models import is_fallen
    from scpg.robot.specs import robot_spec

    spec = robot_spec("hexapod")
    m = mujoco.MjModel.from_xml_path(spec.model_path())
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, spec.body)
    z = float(d.xpos[body][2])
    assert not is_fallen(spec, d, body) and not is_fallen(spec, d, body, ground_m=z - spec.min_height_m - 0.01)
    assert is_fallen(spec, d, body, ground_m=z - spec.min_height_m + 0.01)


def test_a_course_walk_lasts_the_course_unless_told():
    """``--course`` without ``--duration-s`` walks the course's own time (every segment), not the 10 s default."""
    from scpg.robot.compose import COURSES
    from scpg.robot.config import DEFAULT_DURATION_S, WalkConfig

    assert WalkConfig().plan(build_network=False).duration_s == DEFAULT_DURATION_S == 10.0
    mixed = WalkConfig(course="mixed").plan(build_network=False)
    assert mixed.duration_s == COURSES["mixed"].duration_s > DEFAULT_DURATION_S
    assert WalkConfig(course="mixed", duration_s=4.0).plan(build_network=False).duration_s == 4.0
