"""Does the sensor help? On the Ant (Gymnasium's Ant-v5) under payload, measured with robot-adapt's open-loop sweep.

The Ant's fastest fixed CPG frequency falls with payload (the sweep), while the paper's mapping
raises the frequency with load: so the paper's closed loop walks slower than the open loop under
load, and an inverting conditioning stage (load lowers the frequency) makes the closed loop beat it.
docs/robots.md ("Does the sensor help?") has the 20 s, 5-seed study these 8 s, one-seed walks repeat.
"""

import pytest

pytest.importorskip("mujoco")

from scpg.robot.studies.adapt import robot_adapt  # noqa: E402
from scpg.sensors.fsr import SensorConditioning  # noqa: E402

#: The stage used in docs/robots.md and `make robot-results`: the closed loop's mean FSR readings at 0 and
#: 4 kg (0.7210 and 1.7077 V, docs/results/robot/adapt-ant-payload/report.json) mapped to 4 V and 0 V.
INVERTING = SensorConditioning.through(0.72098078803, 1.707692550896, 4.0, 0.0)


def test_the_inverting_stage_is_the_one_the_committed_study_uses():
    assert (INVERTING.gain, INVERTING.offset_v) == (-4.0539, 6.9228)


def test_an_inverting_sensor_stage_makes_the_closed_loop_beat_the_open_loop_under_payload(tmp_path):
    rep = robot_adapt(tmp_path / "inverting", "ant", "payload", (0.0, 4.0), (1,), 8.0,
                      sensor_gain=INVERTING.gain, sensor_offset_v=INVERTING.offset_v, open_voltages=(0.0, 4.0))
    v = rep["verdict"]
    closed, open_ = (rep["modes"][m]["per_value"][1] for m in ("closed", "open"))
    # measured with the graded preset: 0.152 against 0.126 m/s at 4 kg, CoT 9.0 against 9.9
    assert v["sensor_helps"] and 4.0 in v["closed_beats_open_speed_at"] and 4.0 in v["closed_beats_open_cot_at"]
    assert closed["mean_speed_m_s"] > 1.1 * open_["mean_speed_m_s"]
    assert v["closed_frequency_slope_sign"] == -1 and v["closed_frequency_range_hz"] > 1.0   # measured 1.62 Hz
    sweep = {p["value"]: p for p in rep["sweep"]["per_value"]}
    assert sweep[0.0]["fastest_voltage_v"] == 4.0 and sweep[4.0]["fastest_voltage_v"] == 0.0   # the reason
    assert all(p["closed_over_fastest"] > 0.7 for p in sweep.values())                          # measured 0.97, 0.76
    # ... but against the strongest baseline, a fixed voltage tuned over the sweep, it loses at 4 kg:
    assert rep["sweep"]["closed_slowest_m_s"] < rep["sweep"]["best_single_voltage_slowest_m_s"]  # 0.152 < 0.199
    assert "beats the open loop on speed at 4kg" in (tmp_path / "inverting" / "table.md").read_text()


def test_with_the_papers_direct_reading_the_closed_loop_is_slower_than_the_open_loop_under_payload(tmp_path):
    rep = robot_adapt(tmp_path / "paper", "ant", "payload", (0.0, 4.0), (1,), 8.0)
    closed, open_ = (rep["modes"][m]["per_value"][1] for m in ("closed", "open"))
    assert rep["verdict"]["closed_frequency_slope_sign"] == 1      # the graded rhythm follows the load up
    assert closed["mean_speed_m_s"] < open_["mean_speed_m_s"]      # measured 0.157 against 0.174 m/s at 4 kg
    assert 4.0 not in rep["verdict"]["closed_beats_open_speed_at"]


def test_only_a_forward_walk_can_beat_on_speed_and_a_margin_is_required():
    from scpg.robot.studies.adapt import _verdict

    def pv(value, speed, sd=0.0, cot=None):
        return {"value": value, "cpg_frequency_hz": 10.0, "mean_speed_m_s": speed, "mean_speed_sd_m_s": sd,
                "cost_of_transport": cot, "cost_of_transport_sd": 0.0}

    report = {"modes": {"closed": {"slope_hz_per_n": 0.0, "per_value": [pv(0, -0.05), pv(1, 0.30, 0.01, 9.0),
                                                                       pv(2, 0.20, 0.05), pv(3, 0.104)]},
                        "open": {"slope_hz_per_n": 0.0, "per_value": [pv(0, -0.14), pv(1, 0.20, 0.01, 17.0),
                                                                     pv(2, 0.17, 0.01), pv(3, 0.100)]}}}
    v = _verdict(report)
    # 0: circling less is not walking faster; 2: within the closed loop's own sd; 3: within 5 %
    assert v["closed_beats_open_speed_at"] == [1] and v["closed_beats_open_cot_at"] == [1]
    assert v["closed_faster_at"] == 3 and v["sensor_helps"]    # faster means forward too


def test_a_closed_loop_that_falls_more_does_not_beat_the_open_loop():
    from scpg.robot.studies.adapt import _title, _verdict

    def pv(value, speed, falls, cot=5.0):
        return {"value": value, "cpg_frequency_hz": 10.0, "mean_speed_m_s": speed, "mean_speed_sd_m_s": 0.0,
                "cost_of_transport": cot, "cost_of_transport_sd": 0.0, "falls": falls}

    # as measured on the quadruped at 4 kg: faster (0.595 against 0.530 m/s) but 7 falls against 2
    report = {"model": "quadruped", "condition": "payload", "unit": "kg",
              "modes": {"closed": {"slope_hz_per_n": 0.04, "per_value": [pv(0, 0.53, 0), pv(2, 0.59, 0, 2.2),
                                                                         pv(4, 0.595, 7, 1.8)]},
                        "open": {"slope_hz_per_n": 0.0, "per_value": [pv(0, 0.53, 0), pv(2, 0.52, 0, 2.0),
                                                                      pv(4, 0.530, 2, 1.5)]}}}
    v = _verdict(report)
    assert v["closed_beats_open_speed_at"] == [2] and v["closed_falls_more_at"] == [4]
    assert v["closed_beats_open_cot_at"] == []
    report["verdict"] = v
    assert "falls more often than the open loop at 4kg" in _title(report)
