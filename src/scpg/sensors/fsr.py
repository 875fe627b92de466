"""The force-sensitive resistor: foot normal force (N) -> sensor voltage (0-5 V).

A thick-film FSR (Interlink 402 class) is a resistance that falls with force as a
power law, ``R(F) = r_at_1n_ohm * (F / 1 N) ** -exponent``, and is practically open
(``r_open_ohm``) below its activation force. It is read as the lower-leg resistor
of a voltage divider: ``V = supply_v * r_divider_ohm / (r_divider_ohm + R(F))``.
The curve is monotonic, 0 V at rest and saturates towards ``supply_v`` as the force
grows. docs/robots.md gives the reasons for the default values; a robot's FSRs are
``sized_for`` its nominal stance load.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from scpg.errors import ConfigError, check_number

#: Arrays of at most this many forces take the element-by-element path (same numbers, less overhead).
SMALL = 16


def _refuse(value: float):
    raise ConfigError(f"foot force = {value!r} N is invalid; allowed: a finite force >= 0 N")


@dataclass(frozen=True)
class FSRModel:
    """Saturating FSR voltage divider.

    Parameters
    ----------
    supply_v : divider supply, V (the microcontroller's ADC reference).
    r_divider_ohm : fixed divider resistor, ohm.
    r_at_1n_ohm : FSR resistance at 1 N, ohm.
    exponent : power-law exponent of R(F) (dimensionless, > 0).
    r_open_ohm : FSR resistance when unloaded or below ``activation_force_n``, ohm.
    activation_force_n : force below which the FSR is open, N.
    """

    supply_v: float = 5.0
    r_divider_ohm: float = 3300.0
    r_at_1n_ohm: float = 10_000.0
    exponent: float = 1.0
    r_open_ohm: float = 1.0e7
    activation_force_n: float = 0.2

    def __post_init__(self) -> None:
        check_number("fsr.supply_v", self.supply_v, low=0.1, high=5.0)
        check_number("fsr.r_divider_ohm", self.r_divider_ohm, low=1.0, high=1e9)
        check_number("fsr.r_at_1n_ohm", self.r_at_1n_ohm, low=1.0, high=1e9)
        check_number("fsr.exponent", self.exponent, low=0.05, high=5.0)
        check_number("fsr.r_open_ohm", self.r_open_ohm, low=1.0, high=1e12)
        check_number("fsr.activation_force_n", self.activation_force_n, low=0.0, high=1e4)

    def resistance_ohm(self, force_n):
        """FSR resistance (ohm) at a normal force (N, >= 0; scalar or array)."""
        f = np.asarray(force_n, dtype=float)
        if f.ndim == 1 and f.size <= SMALL:
            return np.array(self._resistances(f))
        bad = ~np.isfinite(f) | (f < 0)
        if np.any(bad):
            _refuse(float(f.ravel()[np.argmax(bad.ravel())]))
        # the floor keeps the power finite (no divide warning) for a force of 0, which the open branch replaces
        r = self.r_at_1n_ohm * np.power(np.maximum(f, 1e-30), -self.exponent)
        r = np.where(f < self.activation_force_n, self.r_open_ohm, np.minimum(r, self.r_open_ohm))
        return float(r) if r.ndim == 0 else r

    def voltage_v(self, force_n):
        """Divider output (V, in [0, supply_v]) at a normal force (N)."""
        f = np.asarray(force_n, dtype=float)
        if f.ndim == 1 and f.size <= SMALL:
            top, rd = self.supply_v * self.r_divider_ohm, self.r_divider_ohm
            return np.array([top / (rd + r) for r in self._resistances(f)])
        r = np.asarray(self.resistance_ohm(f))
        v = self.supply_v * self.r_divider_ohm / (self.r_divider_ohm + r)
        return float(v) if v.ndim == 0 else v

    def _resistances(self, f: np.ndarray) -> list[float]:
        """The array path's numbers for a few forces (a controller's feet, every control step), element by
        element: the same ``np.power`` on the same array, the rest in exact float arithmetic, no masks."""
        values = f.tolist()
        for x in values:
            if not 0.0 <= x < math.inf:
                _refuse(x)
        powers = np.power(np.maximum(f, 1e-30), -self.exponent).tolist()
        r1, r_open, active = self.r_at_1n_ohm, self.r_open_ohm, self.activation_force_n
        return [r_open if x < active else min(r1 * q, r_open) for x, q in zip(values, powers)]

    def sized_for(self, force_n: float) -> "FSRModel":
        """The same FSR with the divider resistor equal to R(force_n): that force reads supply_v / 2.

        ``dV/d(ln F)`` of a divider is largest where the fixed resistor equals the FSR's
        resistance, so this puts the sensor's most sensitive point at the expected load.
        """
        check_number("nominal foot force", force_n, low=self.activation_force_n, low_open=True, high=1e5)
        return replace(self, r_divider_ohm=float(self.resistance_ohm(force_n)))


@dataclass(frozen=True)
class SensorConditioning:
    """A signal-conditioning stage between the FSR reading and the Ref mapping:
    ``V_ref = clip(offset_v + gain * V_fsr, 0, supply_v)``.

    The paper feeds the divider's voltage to the mapping directly (``gain = 1``, ``offset_v = 0``,
    the default). On hardware this is an op-amp stage before the ADC; in software it is applied to
    every reading, simulated or real. A negative gain makes load *lower* the CPG frequency
    (docs/robots.md, "Does the sensor help?", measures where that pays).

    Parameters
    ----------
    gain : V per V (dimensionless), in [-20, 20].
    offset_v : V, in [-100, 100].
    supply_v : the ADC range's top, V (the output is clipped to [0, supply_v]).
    """

    gain: float = 1.0
    offset_v: float = 0.0
    supply_v: float = 5.0

    def __post_init__(self) -> None:
        check_number("sensor_gain", self.gain, low=-20.0, high=20.0)
        check_number("sensor_offset_v", self.offset_v, low=-100.0, high=100.0, unit="V")
        check_number("sensor supply_v", self.supply_v, low=0.1, high=5.0, unit="V")

    @property
    def is_identity(self) -> bool:
        return self.gain == 1.0 and self.offset_v == 0.0

    def apply(self, voltage_v: float) -> float:
        """The conditioned reading (V, in [0, supply_v]) of an FSR reading (V)."""
        if self.is_identity:
            return float(voltage_v)
        return float(min(max(self.offset_v + self.gain * float(voltage_v), 0.0), self.supply_v))

    @classmethod
    def through(cls, v_low: float, v_high: float, out_low: float, out_high: float) -> "SensorConditioning":
        """The stage that maps reading ``v_low`` to ``out_low`` and ``v_high`` to ``out_high`` (V)."""
        if v_high == v_low:
            raise ConfigError(f"v_high = v_low = {v_low!r} V; allowed: two different readings")
        gain = (out_high - out_low) / (v_high - v_low)
        return cls(gain=round(gain, 4), offset_v=round(out_low - gain * v_low, 4))
