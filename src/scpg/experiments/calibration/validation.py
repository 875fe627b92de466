"""The calibration's validation on held-out seeds, and the acceptance checks."""

from __future__ import annotations

import hashlib

import numpy as np

from scpg.experiments.calibration.ablation import AblationRow, roles_act
from scpg.experiments.calibration.objective import (
    STEPS_0V,
    STEPS_5V,
    STEPS_MS,
    Condition,
    measure,
    network,
    r_squared,
    rates_per_step,
    run_batch,
)
from scpg.experiments.calibration.settings import Settings, Targets
from scpg.model.presets import cpg_ab_network
from scpg.sensors.mapping import SensorMapping
from scpg.sensors.schedule import paper_protocol
from scpg.studies import StudyContext, one_dict, run_chunks


def _validation_task(arg) -> dict:
    """A task: one validation condition on the held-out seeds."""
    kind, params, value, s = arg
    s = Settings.from_dict(s)
    c, t0, seeds = s.criteria, s.transient_ms, list(s.validation_seeds)
    net = network(params, s)
    if kind in ("rate", "voltage"):
        rate = value if kind == "rate" else SensorMapping().rate_hz(value)
        dur = s.validation_duration_ms if kind == "rate" else s.lockup_duration_ms
        res = run_batch([net] * len(seeds), seeds, rates_per_step([rate] * len(seeds), int(round(dur))), dur)
        return {"ref_rate_hz": rate, **Condition.of([measure(r, t0, c) for r in res]).to_json()}
    if kind == "steps":
        per = paper_protocol("paper-steps").rate_hz_at(np.arange(int(STEPS_MS)) * 1.0)
        res = run_batch([net] * len(seeds), seeds, np.broadcast_to(per, (len(seeds), len(per))), STEPS_MS)
        rows = [measure(r, t0, c, STEPS_0V + STEPS_5V) for r in res]
        return {**Condition.of(rows).to_json(), "low_hz": float(np.mean([np.mean(r["windows_hz"][:3]) for r in rows])),
                "high_hz": float(np.mean([np.mean(r["windows_hz"][3:]) for r in rows]))}
    n, i_st = value
    ab = cpg_ab_network(n=n, i_st=i_st, **{**params, **s.fixed()})
    res = run_batch([ab] * len(seeds), seeds, None, s.validation_duration_ms)
    return Condition.of([measure(r, t0, c) for r in res]).to_json()


def validation(params: dict, settings: Settings, ctx: StudyContext) -> dict:
    """Every target on the held-out seeds: the sweep, the steps, 10 s holds over 0-5 V, CPG_AB, sizes."""
    s = settings.to_dict()
    tasks = [(f"validate-rate={r:g}", _validation_task, ("rate", params, r, s)) for r in settings.validation_rates_hz]
    tasks += [(f"validate-volt={v:g}", _validation_task, ("voltage", params, v, s)) for v in settings.lockup_voltages]
    tasks += [("validate-steps", _validation_task, ("steps", params, None, s))]
    tasks += [(f"validate-ab-n={n}", _validation_task, ("ab", params, (n, 2.2), s)) for n in settings.validation_sizes]
    tasks += [("validate-ab-10na", _validation_task, ("ab", params, (100, 10.0), s))]
    fp = hashlib.sha256(repr((params, s)).encode()).hexdigest()[:16]
    done = dict(zip([t[0] for t in tasks], run_chunks("calibrate-validation", fp, tasks,
                                                       ctx.under("validation"), one_dict)))
    sweep = {f"{r:g}": done[f"validate-rate={r:g}"] for r in settings.validation_rates_hz}
    means = [c["mean_hz"] for c in sweep.values()]
    return {
        "seeds": [min(settings.validation_seeds), max(settings.validation_seeds)],
        "n_seeds": len(settings.validation_seeds),
        "sweep": sweep,
        "sweep_steps_hz": [float(x) for x in np.diff(means)],
        "sweep_r2": r_squared(settings.validation_rates_hz, means),
        "hold": {f"{v:g}": done[f"validate-volt={v:g}"] for v in settings.lockup_voltages},
        "steps": done["validate-steps"],
        "cpg_ab": {f"{n}": done[f"validate-ab-n={n}"] for n in settings.validation_sizes},
        "cpg_ab_10na": done["validate-ab-10na"],
    }


def validation_checks(v: dict, ablation_rows: list[AblationRow], t: Targets = Targets()) -> dict[str, bool]:
    """The graded preset's acceptance targets on the validation record and the ablation."""
    sweep = list(v["sweep"].values())
    steps = v["sweep_steps_hz"]
    sizes = {int(k): c for k, c in v["cpg_ab"].items()}
    return {
        "mean sweep strictly rising": all(d > 0 for d in steps),
        f"every step {t.step_min_hz:g}-{t.step_max_hz:g} Hz": all(t.step_min_hz <= d <= t.step_max_hz for d in steps),
        f"sweep R² >= {t.min_r2:g}": v["sweep_r2"] >= t.min_r2,
        f"sweep low end within {t.end_tol:g} Hz of {t.f_ref0:g}": abs(sweep[0]["mean_hz"] - t.f_ref0) <= t.end_tol,
        f"sweep high end within {t.end_tol:g} Hz of {t.f_ref180:g}":
            abs(sweep[-1]["mean_hz"] - t.f_ref180) <= t.end_tol,
        "100 % healthy at every Ref rate": all(c["healthy_fraction"] == 1.0 for c in sweep),
        "no lock-up in 10 s holds": all(c["locked_fraction"] == 0.0 for c in v["hold"].values()),
        f"population-size sd < {t.max_sd_40:g} Hz from 40": all(c["sd_hz"] < t.max_sd_40 for c in sizes.values()),
        "CPG_AB alone within 10 % of 11.6 Hz": 100 in sizes and abs(sizes[100]["mean_hz"] - t.f_ab_2p2na)
        <= 0.1 * t.f_ab_2p2na,
        f"every role of the topology acts by >= {t.min_role_effect_hz:g} Hz": roles_act(ablation_rows, t),
        f"CPG_AB alone at 10 nA >= {t.min_speedup_10na:g} x as fast as at 2.2 nA": 100 in sizes
        and v["cpg_ab_10na"]["mean_hz"] >= t.min_speedup_10na * sizes[100]["mean_hz"],
    }


# --------------------------------------------------------------------------- the whole calibration
