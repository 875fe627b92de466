"""The calibration's ablation: each role of the paper removed, and whether it acts in the paper's direction."""

from __future__ import annotations

from dataclasses import dataclass

from scpg.experiments.calibration.objective import (
    PARTS,
    ROLE_EFFECTS,
    ROLES,
    Condition,
    ablated,
    measure,
    network,
    rates_per_step,
    role_reading_effect,
    run_batch,
)
from scpg.experiments.calibration.settings import Settings, Targets


@dataclass(frozen=True)
class AblationRow:
    """CPG_AB with one role's (or part's) projections removed: its frequency at each Ref rate (Hz, from the
    burst intervals), the healthy fraction there, the change against the intact network, and for a role
    how its removal is read (``direction``, :data:`ROLE_EFFECTS`) and the effect read so (``effect_hz``)."""

    removed: str
    kind: str                                 # intact | role | part
    frequency_hz: dict[float, float]          # Ref rate (Hz) -> Hz
    healthy: dict[float, float]               # Ref rate (Hz) -> fraction
    delta_hz: dict[float, float] | None = None
    direction: str | None = None
    effect_hz: float | None = None

    def to_json(self) -> dict:
        """The record's flat form: ``f_ref<rate>_hz``, ``healthy_ref<rate>``, ``delta_ref<rate>_hz`` (built here only)."""
        out: dict = {"removed": self.removed, "kind": self.kind}
        for r in self.frequency_hz:
            out[f"f_ref{r:g}_hz"] = self.frequency_hz[r]
            out[f"healthy_ref{r:g}"] = self.healthy[r]
        for r, d in (self.delta_hz or {}).items():
            out[f"delta_ref{r:g}_hz"] = d
        if self.direction is not None:
            out["direction"], out["effect_hz"] = self.direction, self.effect_hz
        return out

    @classmethod
    def from_json(cls, d: dict) -> "AblationRow":
        """Read the flat form back (parsed here only)."""
        def by_rate(prefix: str, suffix: str) -> dict[float, float]:
            return {float(k[len(prefix):len(k) - len(suffix)]): v for k, v in d.items()
                    if k.startswith(prefix) and k.endswith(suffix)}

        delta = by_rate("delta_ref", "_hz")
        return cls(d["removed"], d["kind"], by_rate("f_ref", "_hz"), by_rate("healthy_ref", ""),
                   delta or None, d.get("direction"), d.get("effect_hz"))


def ablation(params: dict, settings: Settings, seeds=None, rates_hz=None) -> list[AblationRow]:
    """CPG_AB frequency at each Ref rate with each role's projections removed (weight 0), against intact.

    One batched run. Rows of :data:`ROLES` have ``kind`` ``role``; those of :data:`PARTS` ``part``;
    each role's row has ``effect_hz``, its removal read as :data:`ROLE_EFFECTS` says.
    """
    seeds = list(settings.ablation_seeds if seeds is None else seeds)
    rates = list(settings.ablation_rates_hz if rates_hz is None else rates_hz)
    n_steps = int(round(settings.duration_ms))
    base = network(params, settings)
    variants = [("nothing", "intact", base)] + [
        (name, kind, ablated(base, projections))
        for kind, table in (("role", ROLES), ("part", PARTS)) for name, projections in table.items()]
    members = [(net, seed, r) for _, _, net in variants for r in rates for seed in seeds]
    res = run_batch([m[0] for m in members], [m[1] for m in members], rates_per_step([m[2] for m in members], n_steps),
                    settings.duration_ms)
    k = len(seeds)
    measured, at = [], 0
    for name, kind, _ in variants:
        f, healthy = {}, {}
        for r in rates:
            c = Condition.of([measure(x, settings.transient_ms, settings.criteria) for x in res[at:at + k]])
            at += k
            f[r], healthy[r] = c.interval_mean_hz, c.healthy_fraction
        measured.append((name, kind, f, healthy))
    intact = measured[0][2]
    rows = [AblationRow(*measured[0])]
    for name, kind, f, healthy in measured[1:]:
        delta = {r: f[r] - intact[r] for r in rates}
        reading = ROLE_EFFECTS.get(name) if kind == "role" else None
        effect = None if reading is None else role_reading_effect(reading, [intact[r] for r in rates],
                                                                  [f[r] for r in rates])
        rows.append(AblationRow(name, kind, f, healthy, delta, reading, effect))
    return rows


def roles_act(rows: list[AblationRow], t: Targets = Targets()) -> bool:
    """Every role of :data:`ROLE_EFFECTS` changes the frequency by ``min_role_effect_hz`` as its reading says."""
    effects = {r.removed: r.effect_hz for r in rows if r.effect_hz is not None}
    return set(effects) == set(ROLE_EFFECTS) and min(effects.values()) >= t.min_role_effect_hz
