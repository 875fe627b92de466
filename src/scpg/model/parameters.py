"""Parameters of PyNN's standard ``IF_curr_exp`` cell, in PyNN's names and units.

The membrane follows the paper's Eq. 3 (section 2.2.2),

    tau_m dV/dt = (v_rest - V) + R (I_E - I_I + i_offset),   R = tau_m / cm,
    tau_syn_E dI_E/dt = -I_E,     tau_syn_I dI_I/dt = -I_I,

with a spike when V >= v_thresh, after which V is held at v_reset for
tau_refrac (the paper's Eq. 2 plus a refractory period, see docs/model.md).
Units: mV, ms, nF, nA; R is then in MOhm (mV / nA).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from scpg.errors import ConfigError, check_number


def _param(default: float, unit: str, doc: str):
    return field(default=default, metadata={"unit": unit, "doc": doc})


@dataclass(frozen=True)
class LIFParameters:
    """``IF_curr_exp`` parameters. Defaults are the paper's Table 1 (see docs/model.md)."""

    v_rest: float = _param(-55.0, "mV", "resting potential (Table 1 u_rest)")
    v_reset: float = _param(-55.0, "mV", "reset potential (Table 1 u_reset)")
    v_thresh: float = _param(15.0, "mV", "firing threshold (Table 1 u_th)")
    tau_m: float = _param(6.0, "ms", "membrane time constant (Table 1)")
    cm: float = _param(0.1875, "nF", "membrane capacitance (Table 1 c_m)")
    tau_syn_E: float = _param(5.0, "ms", "excitatory synaptic time constant (Table 1)")
    tau_syn_I: float = _param(8.75, "ms", "inhibitory synaptic time constant (Table 1)")
    tau_refrac: float = _param(1.0, "ms", "refractory period (not in the paper; docs/model.md)")
    i_offset: float = _param(0.0, "nA", "constant bias current (the paper's I_st for A and B)")

    def __post_init__(self) -> None:
        for name in ("v_rest", "v_reset", "v_thresh", "i_offset"):
            check_number(name, getattr(self, name), low=-1e4, high=1e4)
        for name in ("tau_m", "cm", "tau_syn_E", "tau_syn_I"):
            check_number(name, getattr(self, name), low=0.0, low_open=True, high=1e5)
        check_number("tau_refrac", self.tau_refrac, low=0.0, high=1e5)
        if self.v_thresh <= self.v_reset:
            raise ConfigError(
                f"v_thresh = {self.v_thresh!r} must be above v_reset = {self.v_reset!r}; "
                f"allowed: v_thresh in ({self.v_reset:g}, inf)"
            )

    @property
    def r_m(self) -> float:
        """Membrane resistance tau_m / cm in MOhm."""
        return self.tau_m / self.cm

    @classmethod
    def from_json(cls, data: dict, where: str = "parameters") -> "LIFParameters":
        """Read back (:func:`scpg.records.from_json`); an unknown name is not an IF_curr_exp parameter."""
        from scpg.records import from_json

        return from_json(cls, data, where, what="an IF_curr_exp parameter")


def units() -> dict[str, str]:
    """Unit of every :class:`LIFParameters` field, from the field metadata."""
    return {f.name: f.metadata["unit"] for f in fields(LIFParameters)}


def propagator(tau_m: float, tau_syn: float, cm: float, h: float) -> float:
    """P21: membrane response (mV) at t+h to a unit synaptic current (nA) at t, exact.

    The exact solution of ``cm dV/dt = (v_rest - V) cm / tau_m + I_s``, ``dI_s/dt = -I_s / tau_syn``
    over one step ``h`` (ms): ``tau_m tau_s / (cm (tau_s - tau_m)) (exp(-h/tau_s) - exp(-h/tau_m))``,
    and ``h / cm * exp(-h/tau_m)`` when the two time constants are equal (NEST's iaf_psc_exp).
    """
    p22 = math.exp(-h / tau_m)
    if abs(tau_syn - tau_m) < 1e-9 * tau_m:
        return h / cm * p22
    return tau_m * tau_syn / (cm * (tau_syn - tau_m)) * (math.exp(-h / tau_syn) - p22)
