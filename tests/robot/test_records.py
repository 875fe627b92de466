"""The walk's records: any valid WalkConfig composes into its plan, and goes through the command line whole; a plan
varied by a path walks as the flat config varied by its field."""

from __future__ import annotations

from dataclasses import fields

from hypothesis import HealthCheck, given, settings
from tests.strategies import walk_configs

from scpg.cli import _parser
from scpg.flags import flag_name, options_of
from scpg.robot.config import WalkConfig


def argv_of(cfg: WalkConfig) -> list[str]:
    """``scpg robot`` flags that ask for ``cfg``."""
    out = ["robot"]
    for f in fields(WalkConfig):
        value = getattr(cfg, f.name)
        spec = f.metadata["cli"]
        if spec["negate"]:
            out += [] if value else [spec["negate"]]
        elif isinstance(value, bool):
            out += [flag_name(f)] if value else []
        elif value is not None:
            text = ",".join(value) if isinstance(value, tuple) else repr(value) if isinstance(value, float) else str(value)
            out += [f"{flag_name(f)}={text}"]
    return out


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(walk_configs())
def test_every_walk_goes_through_the_command_line_whole(cfg):
    args = _parser("robot").parse_args(argv_of(cfg))
    assert WalkConfig(**options_of(args, WalkConfig)) == cfg


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(walk_configs())
def test_the_plan_carries_every_setting(cfg):
    plan = cfg.plan()
    body, world, controller, camera, pacing = plan.body, plan.world, plan.controller, plan.camera, plan.pacing
    assert (plan.duration_s, plan.schedule, plan.fall_guard, plan.seed) == (cfg.duration_s, cfg.commands,
                                                                           cfg.fall_guard, cfg.seed)
    assert (plan.start.speed, plan.start.turn, plan.start.heading_deg) == (cfg.speed, cfg.turn, cfg.heading_deg)
    assert (body.model, body.payload_kg) == (cfg.model, cfg.payload_kg)
    assert (world.friction, world.slope_deg, world.roughness_m, world.seed) == (
        cfg.friction, cfg.slope_deg, cfg.roughness_m, cfg.seed)
    chain = controller.sensors
    assert (chain.feet, chain.rate_hz, chain.open_loop_voltage_v) == (cfg.sensor_feet, cfg.sensor_rate_hz,
                                                                      cfg.open_loop_voltage_v)
    assert (chain.conditioning.gain, chain.conditioning.offset_v) == (cfg.sensor_gain, cfg.sensor_offset_v)
    assert (controller.backend, controller.seed, controller.gait, controller.mapping, controller.time_scale) == (
        cfg.backend, cfg.seed, cfg.gait, cfg.mapping, cfg.time_scale)
    assert (controller.guard is None) == (cfg.lock_guard == "off")
    assert (controller.network is None) == (cfg.preset == "paper")
    assert (controller.reflexes is None) == (cfg.reflexes == "none")
    if controller.reflexes is not None:
        assert controller.reflexes.stumble == (cfg.reflexes == "full")
    assert (camera is None) == (not cfg.video) and pacing.realtime == cfg.realtime
    if camera is not None:
        assert (camera.fps, camera.width, camera.height) == (cfg.video_fps, cfg.width, cfg.height)


def test_a_path_varies_one_leaf_and_names_what_it_does_not_know():
    import pytest

    from scpg.errors import ConfigError
    from scpg.robot.compose import with_path

    plan = WalkConfig(model="hexapod", payload_kg=0.5).plan()
    heavier = with_path(plan, "body.payload_kg", 1.5)
    assert heavier.body.payload_kg == 1.5 and heavier.world == plan.world and heavier.controller == plan.controller
    assert with_path(plan, "controller.sensors.rate_hz", 50.0).controller.sensors.rate_hz == 50.0
    with pytest.raises(ConfigError, match="path = 'body.mass_kg': 'mass_kg' is not a field of Body; allowed: model"):
        with_path(plan, "body.mass_kg", 1.0)
    with pytest.raises(ConfigError, match="payload_kg = -1"):           # the record on the way checks its value
        with_path(plan, "body.payload_kg", -1.0)


def test_a_plan_varied_by_a_path_walks_as_the_flat_config_varied_by_its_field():
    """What ``scpg robot-adapt`` now does (a path of the plan) walks bit for bit as what it did (a flat field)."""
    import pytest

    pytest.importorskip("mujoco")
    import numpy as np

    from scpg.robot.compose import with_path
    from scpg.robot.config import CONDITION_PATHS
    from scpg.robot.simulation.run import walk

    flat = walk(WalkConfig(model="quadruped", duration_s=1.0, seed=4, slope_deg=5.0))
    path = walk(with_path(WalkConfig(model="quadruped", duration_s=1.0, seed=4).plan(), CONDITION_PATHS["slope"], 5.0))
    assert flat.config is not None and path.config is None and path.plan == flat.plan
    for key in ("x_m", "z_m", "q_rad", "foot_force_n", "ref_rate_hz"):
        np.testing.assert_array_equal(path.traces[key], flat.traces[key])
    np.testing.assert_array_equal(path.network_result.spikes.times_ms, flat.network_result.spikes.times_ms)
