"""Per-leg feedback inside the spiking network (``--feedback spiking-legs``, :mod:`scpg.model.leg_feedback`): each
leg's FSR drives its own Poisson population, and a detector of spikes sees a foot loaded in mid-swing."""

from __future__ import annotations

import numpy as np
import pytest

from scpg.errors import ConfigError
from scpg.instantiation import source_rates_hz
from scpg.model import paper_network
from scpg.model.leg_feedback import LegFeedback, leg_population, with_leg_feedback
from scpg.model.network import CellType, Receptor

LEGS = ("L1", "R1")


def test_each_leg_adds_a_sensor_a_copy_and_a_detector_in_pynn_terms():
    base = paper_network()
    fb = LegFeedback()
    net = with_leg_feedback(base, LEGS, fb)
    assert net.population_names[:len(base.populations)] == base.population_names     # the sCPG untouched
    assert net.projections[:len(base.projections)] == base.projections
    for leg in LEGS:
        s, w, e = (net.population(leg_population(r, leg)) for r in ("sensor", "copy", "detector"))
        assert (s.name, w.name, e.name) == (f"S_{leg}", f"W_{leg}", f"E_{leg}")
        assert s.cell_type is w.cell_type is CellType.SPIKE_SOURCE_POISSON and e.cell_type is CellType.IF_CURR_EXP
        assert e.lif == fb.detector_cell and e.lif.i_offset == 0.0
        into = {(p.pre, p.receptor) for p in net.projections if p.post == e.name}
        assert into == {(s.name, Receptor.EXCITATORY), (w.name, Receptor.INHIBITORY)}
    assert net.sensor_population == "Ref"
    with pytest.raises(ConfigError, match="'E_L1' is in the network already"):
        with_leg_feedback(net, ("L1",))
    with pytest.raises(ConfigError, match="leg_feedback.copy_rate_hz"):
        LegFeedback(copy_rate_hz=2000.0)
    with pytest.raises(ConfigError, match="leg_feedback.window end"):
        LegFeedback(window=(0.5, 0.2))


@pytest.mark.parametrize("backend", ["native", "brian2"])
def test_the_detector_fires_for_a_loaded_foot_only_while_the_copy_is_silent(backend):
    """The circuit's truth table, on measured spikes (200 ms of network time per case, seed 3): loaded foot and
    silent copy (mid-swing) -> the detector fires; a copy on (stance) or an unloaded foot -> it stays silent."""
    from scpg.backends.registry import get_backend

    if backend == "brian2":
        pytest.importorskip("brian2")
    net = with_leg_feedback(paper_network(), ("L1",))
    fb = LegFeedback()
    e0, e1 = None, None

    def detector_spikes(sensor_hz, copy_hz):
        nonlocal e0, e1
        session = get_backend(backend).open(net, [3])
        e0, e1 = session.slices["E_L1"]
        rates = source_rates_hz(net, {"Ref": 80.0, "S_L1": sensor_hz, "W_L1": copy_hz})
        chunk = session.advance(200, source_rates_hz=rates)[0]
        return int(chunk[:, e0:e1].sum())

    loaded, light = 85.5, 0.0                      # 2.5 V (a foot at its nominal stance load) and 0 V (in the air)
    stumble = detector_spikes(loaded, 0.0)
    stance = detector_spikes(loaded, fb.copy_rate_hz)
    swing_clear = detector_spikes(light, 0.0)
    assert stumble >= 50                            # measured 10 cells x 200 ms: hundreds of spikes
    assert stance <= 2 and swing_clear == 0


def _controller(backend: str):
    from scpg.robot.compose import ControllerConfig
    from scpg.robot.control.controller import SCPGController
    from scpg.robot.specs import robot_spec

    spec = robot_spec("hexapod")
    config = ControllerConfig(backend=backend, seed=5, leg_feedback=LegFeedback(), keep_spikes=False,
                              sensors=ControllerConfig().sensors).resolved(spec)
    return SCPGController(spec.legs, config, spec.gait_parameters, config.timing, nominal_foot_force_n=3.0)


def _drive(ctrl, steps=400):
    """Every foot reads 2.5 V (loaded) all the time, so every swing meets a "stumble": targets and hits per step."""
    from scpg.robot.control.controller import Proprioception

    v = np.full(6, 2.5)
    out, hits = [], []
    for _ in range(steps):
        out.append(ctrl.step(0.01, 2.5, Proprioception(np.full(6, 3.0), (0.0, 0.0), v)))
        hits.append(ctrl.stumble_hits.copy())
    return np.array(out), np.array(hits)


def test_the_detectors_raise_the_stumble_response_and_the_backends_agree():
    """A foot loaded in mid-swing is a stumble the detectors report; the response lifts that swing. Brian 2 gives
    the native engine's targets exactly (the same draws, the same spikes)."""
    ctrl = _controller("native")
    targets, hits = _drive(ctrl)
    assert hits.any() and not hits.all()              # seen in the swing windows, not in stance
    assert ctrl.reflexes.counts.stumbles > 0 and ctrl.reflexes.stumble.max() > 0.3
    pytest.importorskip("brian2")
    n = 90                                            # the first hit comes at step 56 (measured), 15 by step 80
    brian_targets, brian_hits = _drive(_controller("brian2"), n)
    assert brian_hits.any()
    assert np.array_equal(brian_hits, hits[:n]) and np.array_equal(brian_targets, targets[:n])


def test_the_spiking_legs_refuse_what_they_cannot_work_with():
    from scpg.robot.compose import ControllerConfig
    from scpg.robot.control.config import ReflexParameters
    from scpg.robot.control.controller import Proprioception

    with pytest.raises(ConfigError, match="with reflexes is not allowed"):
        ControllerConfig(leg_feedback=LegFeedback(), reflexes=ReflexParameters())
    with pytest.raises(ConfigError, match="with a board link is not allowed"):
        ControllerConfig(leg_feedback=LegFeedback(), board_latency_ms=5.0)
    with pytest.raises(ConfigError, match="mapping = 'drive' is not allowed"):
        ControllerConfig(leg_feedback=LegFeedback(), mapping="drive")
    ctrl = _controller("native")
    with pytest.raises(ConfigError, match="fsr_voltages_v = None"):
        for _ in range(5):
            ctrl.step(0.01, 2.5, Proprioception(np.full(6, 3.0)))


@pytest.mark.robot
def test_a_walk_with_spiking_legs_records_its_feedback_and_its_stumbles(tmp_path, capsys):
    """``scpg robot --feedback spiking-legs`` on the 2 cm floor: the summary says so, and the detectors' stumbles
    are counted; a walk without it has none."""
    import json

    from scpg.cli import main

    for fb in ("spiking-legs", "none"):
        out = tmp_path / fb
        assert main(["robot", "--model", "hexapod", "--duration-s", "4", "--seed", "3", "--roughness-m", "0.02",
                     "--no-video", "--feedback", fb, "--out", str(out)]) == 0
        s = json.loads((out / "summary.json").read_text())
        assert s["feedback"] == fb
        if fb == "spiking-legs":
            assert s["reflexes"]["mode"] == "none" and s["reflexes"]["stumbles"] > 0
        else:
            assert s["reflexes"] == {"mode": "none"}
    assert main(["robot", "--feedback", "spiking-arms"]) == 2
    assert "feedback = 'spiking-arms' is not allowed; allowed: 'none', 'spiking-legs'" in capsys.readouterr().err


def test_the_load_population_joins_every_leg_s_sensor_and_fires_faster_under_load():
    """``spiking-load``: one ``Load`` population fed by every leg's sensor (``load_inputs`` of them a cell on
    average); its rate rises with the feet's load, graded (measured on 500 ms of network time, seed 2)."""
    from scpg.backends.registry import get_backend
    from scpg.model.leg_feedback import LOAD

    legs = ("L1", "R1", "L2", "R2")
    fb = LegFeedback(load=True)
    net = with_leg_feedback(paper_network(), legs, fb)
    assert LOAD in net.population_names and LOAD not in with_leg_feedback(paper_network(), legs).population_names
    into = [p for p in net.projections if p.post == LOAD]
    assert sorted(p.pre for p in into) == sorted(f"S_{n}" for n in legs)
    assert all(p.probability == pytest.approx(fb.load_inputs / (fb.sensor_size * len(legs))) for p in into)

    def load_rate(volts):
        session = get_backend("native").open(net, [2])
        a, b = session.slices[LOAD]
        rate = 171.0 * volts / 5.0                         # the Ref map: 0-5 V -> 0-171 Hz
        chunk = session.advance(500, source_rates_hz=source_rates_hz(net, {f"S_{n}": rate for n in legs}))[0]
        return chunk[:, a:b].sum() / ((b - a) * 0.5)

    unloaded, nominal, heavy = load_rate(0.0), load_rate(2.5), load_rate(3.33)   # 0, 1 and 2 stance loads
    assert unloaded == 0.0 and nominal > 20.0              # measured 0, 118 and 155 Hz (177 at 4 V)
    assert heavy > 1.15 * nominal                          # graded: twice the load is seen, not saturated


def test_the_load_population_straightens_the_legs_once_a_payload_comes():
    """The controller learns the load population's rate over the first ``reference_s`` and lengthens the legs
    as it rises (every foot from 2.5 to 3.33 V: twice its load); with the load unchanged the legs stay as
    they are."""
    from scpg.robot.compose import ControllerConfig
    from scpg.robot.control.controller import Proprioception, SCPGController
    from scpg.robot.specs import robot_spec

    spec = robot_spec("biped")

    def extension_after(volts_later):
        config = ControllerConfig(seed=4, leg_feedback=LegFeedback(load=True), keep_spikes=False).resolved(spec)
        ctrl = SCPGController(spec.legs, config, spec.gait_parameters, config.timing, nominal_foot_force_n=30.0)
        for k in range(600):                               # 6 s: 2 s of reference, then the load
            v = 2.5 if k < 250 else volts_later
            ctrl.step(0.01, v, Proprioception(np.full(2, 30.0), (0.0, 0.0), np.full(2, v)))
        return ctrl.load_extension, ctrl._legs_io.reference_hz

    same, reference = extension_after(2.5)
    heavier, _ = extension_after(3.33)
    assert reference is not None and reference > 0.0
    # measured: reference 125 Hz; 0.002 with the load unchanged, 0.056 of the stance depth at twice it (160 Hz)
    assert same < 0.02 and heavier > 0.04 and heavier <= 2 * LegFeedback().load_extension
