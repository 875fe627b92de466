"""The FSR model: force (N) -> voltage (V) is 0 at rest, monotonic, saturating, and the divider arithmetic."""

import numpy as np
import pytest

from scpg.errors import ConfigError
from scpg.sensors.fsr import FSRModel


def test_divider_arithmetic_at_known_points():
    fsr = FSRModel(supply_v=5.0, r_divider_ohm=3300.0, r_at_1n_ohm=10_000.0, exponent=1.0)
    # R(F) = 10 kOhm / F; V = 5 * 3.3 / (3.3 + 10 / F) kOhm.
    assert fsr.resistance_ohm(2.0) == pytest.approx(5000.0)
    assert fsr.voltage_v(2.0) == pytest.approx(5.0 * 3300 / (3300 + 5000))
    # Half scale where R(F) equals the divider resistor: F = 10 / 3.3 N.
    assert fsr.voltage_v(10_000 / 3300) == pytest.approx(2.5)


def test_zero_at_rest_monotonic_and_saturating():
    fsr = FSRModel()
    f = np.linspace(0.0, 500.0, 2001)
    v = fsr.voltage_v(f)
    assert v[0] < 0.01                      # open FSR: 10 MOhm against 3.3 kOhm
    assert np.all(np.diff(v) >= 0)
    assert v[-1] > 4.9 and v.max() <= fsr.supply_v
    # Saturation: the last 100 N add far less voltage than the first 10 N.
    assert v[-1] - fsr.voltage_v(400.0) < 0.05 * (fsr.voltage_v(10.0) - v[0])


def test_below_activation_the_fsr_is_open():
    fsr = FSRModel(activation_force_n=0.2)
    assert fsr.resistance_ohm(0.19) == fsr.r_open_ohm
    assert fsr.resistance_ohm(0.21) < fsr.r_open_ohm


@pytest.mark.parametrize("force", [-0.1, float("nan"), float("inf")])
def test_invalid_force_names_field_and_value(force):
    with pytest.raises(ConfigError, match=r"foot force = .* N is invalid; allowed: a finite force >= 0 N"):
        FSRModel().voltage_v(np.array([1.0, force]))


def test_invalid_parameters_name_the_field():
    with pytest.raises(ConfigError, match=r"fsr.supply_v = 12"):
        FSRModel(supply_v=12.0)
    with pytest.raises(ConfigError, match=r"fsr.exponent"):
        FSRModel(exponent=0.0)


def test_sized_for_puts_half_scale_and_the_steepest_slope_at_the_nominal_load():
    fsr = FSRModel().sized_for(4.5)
    assert fsr.voltage_v(4.5) == pytest.approx(2.5)
    f = np.geomspace(0.5, 50.0, 400)
    slope = np.gradient(fsr.voltage_v(f), np.log(f))          # dV / d ln F
    assert f[np.argmax(slope)] == pytest.approx(4.5, rel=0.05)
    with pytest.raises(ConfigError, match="nominal foot force"):
        FSRModel().sized_for(0.0)


def test_sensor_conditioning_is_an_affine_stage_clipped_to_the_adc_range():
    from scpg.sensors.fsr import SensorConditioning

    assert SensorConditioning().apply(1.234) == 1.234          # the paper's direct reading
    inv = SensorConditioning(gain=-4.0, offset_v=6.9)
    assert inv.apply(0.5) == pytest.approx(4.9)
    assert inv.apply(1.5) == pytest.approx(0.9)
    assert inv.apply(0.1) == 5.0 and inv.apply(2.0) == 0.0      # clipped to [0, 5] V
    fit = SensorConditioning.through(0.72, 1.71, 4.0, 0.0)
    assert fit.apply(0.72) == pytest.approx(4.0, abs=1e-3) and fit.apply(1.71) == pytest.approx(0.0, abs=1e-3)
    with pytest.raises(ConfigError, match=r"sensor_gain = 50\.0 is out of range"):
        SensorConditioning(gain=50.0)
    with pytest.raises(ConfigError, match="two different readings"):
        SensorConditioning.through(1.0, 1.0, 0.0, 5.0)


def test_a_few_feet_read_exactly_what_the_array_formula_gives():
    """A controller's few feet take an element-by-element path (every control step); it must give the
    array formula's numbers bit for bit: the same ``np.power`` on the same array, exact arithmetic for the rest."""
    from scpg.sensors.fsr import SMALL

    rng = np.random.default_rng(3)
    for m in (FSRModel(), FSRModel(exponent=0.7, activation_force_n=0.5), FSRModel().sized_for(20.0)):
        for n in (1, 2, 4, 6, SMALL):
            for _ in range(200):
                f = rng.exponential(5.0, n) * (rng.random(n) > 0.2)   # some unloaded feet
                r = m.r_at_1n_ohm * np.power(np.maximum(f, 1e-30), -m.exponent)
                r = np.where(f < m.activation_force_n, m.r_open_ohm, np.minimum(r, m.r_open_ohm))
                v = m.supply_v * m.r_divider_ohm / (m.r_divider_ohm + r)
                assert np.array_equal(m.resistance_ohm(f), r) and np.array_equal(m.voltage_v(f), v)
