"""Calibration of what the paper lost: the weights of its network figure.

Two stages, each a seeded search scored against the paper's Brian 2 numbers
(section 3.1):

1. CPG_AB alone: cross-inhibition ``w_cross`` and ``tau_refrac`` on a grid, so
   that at I_st = 2.2 nA each population bursts at 5.8 Hz (11.6 Hz together) in
   alternation, and at 10 nA faster (section 3.1.1).
2. Full network: the six weights between CPG_AB, CPG_12 and Ref by seeded
   differential evolution (scipy) in log space, from the best stage-1 candidates, so that the CPG_AB frequency is
   9.5 Hz at Ref = 0 Hz and 14.9 Hz at 180 Hz, rising, and A/B still alternate
   (section 3.3, Fig. "comparison").

``scpg calibrate`` runs both and writes the result (parameters, per-target
values, settings, version) to JSON; the ``paper`` preset reads the saved file.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from scpg import __version__
from scpg.analysis.summary import population_bursts
from scpg.analysis.bursts import alternation_index, burst_frequency_hz
from scpg.backends.native import NativeBackend
from scpg.model.presets import PAPER_FREE_PARAMETERS, cpg_ab_network, paper_network


@dataclass(frozen=True)
class Targets:
    """The paper's Brian 2 numbers (Hz) and the tolerances that scale each error."""

    f_population_2p2na: float = 5.8     # section 3.1.1
    f_ref0: float = 9.5                 # section 3.3
    f_ref180: float = 14.9              # section 3.3
    tolerance_hz: float = 0.5
    min_alternation: float = 0.85
    min_speedup_10na_hz: float = 2.0    # "higher frequency" at 10 nA


@dataclass(frozen=True)
class Settings:
    """Search sizes: seeds, simulated time per network, candidates."""

    seeds: tuple[int, ...] = (101, 102, 103, 104)
    duration_ms: float = 3000.0
    transient_ms: float = 300.0
    shortlist: int = 3
    de_maxiter: int = 10
    de_popsize: int = 6
    search_seed: int = 7
    w_cross_grid: tuple[float, ...] = (0.25, 0.375, 0.5, 0.625, 0.75, 0.875, 1.0, 1.125, 1.25)
    tau_refrac_grid: tuple[float, ...] = (1.0, 2.0)
    sweep_rates_hz: tuple[float, ...] = (0.0, 90.0, 180.0)


STAGE2_KEYS = ("w_a_1", "w_b_2", "w_ref_1", "w_ref_2", "w_1_ab", "w_2_ab")


def _measure(results, transient_ms: float) -> tuple[list[float], list[float], list[float]]:
    """Per result: A+B bursts/s, mean bursts/s per population, alternation."""
    f_ab, f_pop, alt = [], [], []
    for r in results:
        bursts = population_bursts(r.spikes)
        fa = burst_frequency_hz(bursts["A"], transient_ms, r.duration_ms)
        fb = burst_frequency_hz(bursts["B"], transient_ms, r.duration_ms)
        f_ab.append(fa + fb)
        f_pop.append((fa + fb) / 2)
        a = alternation_index(bursts["A"], bursts["B"])
        alt.append(0.0 if math.isnan(a) else a)
    return f_ab, f_pop, alt


def evaluate_cpg_ab(free: dict, settings: Settings, targets: Targets, backend=None) -> dict:
    """Stage-1 metrics and loss of CPG_AB alone at 2.2 nA and 10 nA."""
    backend = backend or NativeBackend()
    out = {}
    for i_st, tag in ((2.2, "2p2na"), (10.0, "10na")):
        net = cpg_ab_network(i_st=i_st, **free)
        f_ab, f_pop, alt = _measure(backend.run(net, None, settings.duration_ms, list(settings.seeds)),
                                    settings.transient_ms)
        out[f"f_ab_{tag}"] = float(np.mean(f_ab))
        out[f"f_population_{tag}"] = float(np.mean(f_pop))
        out[f"alternation_{tag}"] = float(np.mean(alt))
    e = [
        (out["f_population_2p2na"] - targets.f_population_2p2na) / targets.tolerance_hz,
        max(0.0, targets.min_alternation - out["alternation_2p2na"]) / 0.05,
        max(0.0, out["f_ab_2p2na"] + targets.min_speedup_10na_hz - out["f_ab_10na"]) / 1.0,
        max(0.0, 0.5 - out["alternation_10na"]) / 0.1,
    ]
    out["loss"] = float(sum(x * x for x in e))
    return out


def evaluate_full(free: dict, settings: Settings, targets: Targets, backend=None) -> dict:
    """Stage-2 metrics and loss of the full network over constant Ref rates."""
    backend = backend or NativeBackend()
    net = paper_network(**free)
    rates = settings.sweep_rates_hz
    seeds = [s for _ in rates for s in settings.seeds]
    n_steps = int(round(settings.duration_ms / net.dt))
    per_net = np.repeat(np.asarray(rates, float), len(settings.seeds))[:, None] * np.ones((1, n_steps))
    results = backend.run(net, None, settings.duration_ms, seeds, rates_hz=per_net)
    f_ab, _, alt = _measure(results, settings.transient_ms)
    k = len(settings.seeds)
    out = {}
    for j, rate in enumerate(rates):
        out[f"f_ref{rate:g}"] = float(np.mean(f_ab[j * k:(j + 1) * k]))
        out[f"alternation_ref{rate:g}"] = float(np.mean(alt[j * k:(j + 1) * k]))
    f_lo, f_hi = out[f"f_ref{rates[0]:g}"], out[f"f_ref{rates[-1]:g}"]
    e = [(f_lo - targets.f_ref0) / targets.tolerance_hz, (f_hi - targets.f_ref180) / targets.tolerance_hz]
    for j in range(1, len(rates)):  # rising with the Ref rate
        e.append(max(0.0, out[f"f_ref{rates[j - 1]:g}"] - out[f"f_ref{rates[j]:g}"]) / targets.tolerance_hz)
    for rate in rates:
        e.append(max(0.0, targets.min_alternation - out[f"alternation_ref{rate:g}"]) / 0.05)
    out["loss"] = float(sum(x * x for x in e))
    return out


#: Search bounds (nA) of the stage-2 weights, searched in log10 space.
STAGE2_BOUNDS = {"w_a_1": (0.2, 8.0), "w_b_2": (0.5, 16.0), "w_ref_1": (0.1, 4.0), "w_ref_2": (0.02, 1.0),
                 "w_1_ab": (0.2, 8.0), "w_2_ab": (0.005, 0.5)}


def calibrate(settings: Settings = Settings(), targets: Targets = Targets(),
              start: dict | None = None, progress: Callable[[str], None] | None = None) -> dict:
    """Run both stages and return the result record (what ``scpg calibrate`` saves).

    Stage 1 scores the (w_cross, tau_refrac) grid and keeps the ``shortlist`` best; stage 2
    runs scipy's differential evolution (seeded) over the six weights for each, and the
    candidate with the lowest stage-2 loss wins.
    """
    from scipy.optimize import differential_evolution

    say = progress or (lambda msg: None)
    backend = NativeBackend()
    params = dict(PAPER_FREE_PARAMETERS if start is None else start)
    stage1 = []
    for tr in settings.tau_refrac_grid:
        for wc in settings.w_cross_grid:
            m = evaluate_cpg_ab({**params, "w_cross": wc, "tau_refrac": tr}, settings, targets, backend)
            stage1.append({"w_cross": wc, "tau_refrac": tr, **m})
            say(f"stage 1 w_cross={wc:g} tau_refrac={tr:g}: loss {m['loss']:.3f} "
                f"f_pop(2.2 nA)={m['f_population_2p2na']:.2f} Hz alt={m['alternation_2p2na']:.2f} "
                f"f_AB(10 nA)={m['f_ab_10na']:.2f} Hz")
    shortlist = sorted(stage1, key=lambda r: r["loss"])[: settings.shortlist]

    bounds = [tuple(math.log10(b) for b in STAGE2_BOUNDS[k]) for k in STAGE2_KEYS]
    stage2, best = [], None
    for cand1 in shortlist:
        base = {**params, "w_cross": cand1["w_cross"], "tau_refrac": cand1["tau_refrac"]}

        def loss(x, base=base):
            free = {**base, **{k: float(round(10 ** v, 4)) for k, v in zip(STAGE2_KEYS, x)}}
            m = evaluate_full(free, settings, targets, backend)
            stage2.append({"w_cross": base["w_cross"], "tau_refrac": base["tau_refrac"],
                           **{k: free[k] for k in STAGE2_KEYS}, **m})
            return m["loss"]

        res = differential_evolution(loss, bounds, seed=settings.search_seed, maxiter=settings.de_maxiter,
                                     popsize=settings.de_popsize, polish=False, tol=0.0)
        free = {**base, **{k: float(round(10 ** v, 4)) for k, v in zip(STAGE2_KEYS, res.x)}}
        m = evaluate_full(free, settings, targets, backend)
        say(f"stage 2 from w_cross={base['w_cross']:g} tau_refrac={base['tau_refrac']:g}: loss {m['loss']:.3f} "
            + " ".join(f"{k}={v:.2f}" for k, v in m.items() if k.startswith("f_")))
        if best is None or m["loss"] < best[1]["loss"]:
            best = (free, m, cand1)
    free, m, cand1 = best
    return {
        "parameters": {k: free[k] for k in PAPER_FREE_PARAMETERS},
        "stage1_best": cand1,
        "stage2_best": m,
        "stage1": stage1,
        "stage2": stage2,
        "settings": asdict(settings),
        "targets": asdict(targets),
        "scpg_version": __version__,
        "command": "scpg calibrate",
    }


def save(record: dict, path: str | Path) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(record, indent=1) + "\n")
