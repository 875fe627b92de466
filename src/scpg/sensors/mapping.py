"""From the force-sensitive resistor's voltage (0-5 V) to the Ref Poisson rate (Hz).

The paper (section 2.2.2, Eq. 4) gives ``f = (280 V - 950) / 3``, which is 150 Hz at
5 V and negative below 3.39 V, while its text says 5 V gives 171 Hz (Fig. "0 V / 5 V")
and that at 0 V Ref is silent. Both readings are offered; docs/model.md explains
why the default is the linear map 0 V -> 0 Hz, 5 V -> 171 Hz.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from scpg.errors import ConfigError, check_choice, check_number

V_MIN = 0.0
V_MAX = 5.0


class MappingKind(str, Enum):
    LINEAR = "linear"          # rate_at_0v_hz + V / 5 V * (rate_at_5v_hz - rate_at_0v_hz)
    PAPER_EQ4 = "paper-eq4"    # max(0, (280 V - 950) / 3), the paper's Eq. 4, clamped at 0 Hz


@dataclass(frozen=True)
class SensorMapping:
    """Voltage-to-rate map of the sensor coupling.

    Parameters
    ----------
    kind : ``linear`` (default) or ``paper-eq4``.
    rate_at_0v_hz, rate_at_5v_hz : end points of the linear map, in Hz.
    """

    kind: MappingKind = MappingKind.LINEAR
    rate_at_0v_hz: float = 0.0
    rate_at_5v_hz: float = 171.0

    def __post_init__(self) -> None:
        kind = self.kind.value if isinstance(self.kind, Enum) else self.kind
        object.__setattr__(self, "kind", MappingKind(check_choice("sensor.kind", kind, [k.value for k in MappingKind])))
        check_number("sensor.rate_at_0v_hz", self.rate_at_0v_hz, low=0.0, high=1000.0)
        check_number("sensor.rate_at_5v_hz", self.rate_at_5v_hz, low=0.0, high=1000.0)

    def rate_hz(self, voltage_v):
        """Ref rate in Hz for a voltage (scalar or array) in [0, 5] V; raises on NaN or out of range."""
        if isinstance(voltage_v, float) and V_MIN <= voltage_v <= V_MAX:   # the control loop's case, per step
            if self.kind is MappingKind.PAPER_EQ4:
                return max(0.0, (280.0 * voltage_v - 950.0) / 3.0)
            return self.rate_at_0v_hz + (voltage_v - V_MIN) / (V_MAX - V_MIN) * (self.rate_at_5v_hz - self.rate_at_0v_hz)
        v = np.asarray(voltage_v, dtype=float)
        check_voltage(v)
        if self.kind is MappingKind.PAPER_EQ4:
            rate = np.maximum(0.0, (280.0 * v - 950.0) / 3.0)
        else:
            rate = self.rate_at_0v_hz + (v - V_MIN) / (V_MAX - V_MIN) * (self.rate_at_5v_hz - self.rate_at_0v_hz)
        return float(rate) if rate.ndim == 0 else rate


def check_voltage(voltage_v, field: str = "sensor voltage") -> None:
    """Raise :class:`ConfigError` unless every value is a finite number in [0, 5] V."""
    if type(voltage_v) is float and V_MIN <= voltage_v <= V_MAX:   # a controller's sample, every control step
        return
    v = np.asarray(voltage_v, dtype=float)
    bad = ~np.isfinite(v) | (v < V_MIN) | (v > V_MAX)
    if np.any(bad):
        first = float(v.ravel()[np.argmax(bad.ravel())])
        what = "is not a number" if np.isnan(first) else "is not finite" if np.isinf(first) else "is out of range"
        shown = "nan" if np.isnan(first) else repr(first)
        raise ConfigError(f"{field} = {shown} V {what}; allowed: [{V_MIN:g}, {V_MAX:g}] V")
