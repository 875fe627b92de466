"""Calibration of what the paper lost: the weights of its network figure, scored on the *shape* of the response.

The paper's point is that the CPG frequency follows the sensor. A preset whose sweep has
plateaus (the ``paper-v2`` preset: 9.7 Hz from 0 to 40 Hz, 12.4 Hz from 70 to 140 Hz) meets the
two ends and still does not adapt where a robot operates, so the search scores the whole
sweep, 0-180 Hz on a 20 Hz grid, not only its ends.

1. **Search**: CMA-ES (Hansen's ``cma``, seeded) over the nine inter-population weights in log
   space (:data:`SPACE`), from :attr:`Settings.start`; the refractory period and the delay are
   fixed settings (:attr:`Settings.tau_refrac`, :attr:`Settings.delay`). A generation is scored as
   one batched native run per condition kind, each seed's connection pairs drawn once and
   re-weighted (:func:`evaluate_generation`). The objective (:func:`graded_errors`) is the
   weighted RMS, in tolerances, of: the sweep's two ends, every 20 Hz step inside a band, the
   linearity (R²), CPG_AB alone at 2.2 nA, the population-size sd at 40 cells, the 5 V steps,
   and the two CPG-side roles of the paper (1 inhibits CPG_AB, 2 excites CPG_AB) each acting by
   a margin; plus ``failure_weight`` times the worst unhealthy fraction of the fit seeds.
2. **The 8 Hz leg**: the paper's 8 Hz at 0 V (its steps figure) contradicts its 9.5 Hz at the
   same 0 Hz input (its sweep). A second CMA-ES leg starts from the graded leg's best and also
   weighs the 0 V steps' distance from 8 Hz; the Pareto front of all trials on
   (graded error, 8 Hz error) says what 8 Hz costs (:func:`pareto_front`).
3. **Choice** (:func:`choose`): the graded leg's best trials are scored again on separate
   selection seeds (against the winner's curse); in that order, the first whose four roles the
   paper names act in the paper's direction by ``min_role_effect_hz`` (:func:`ablation`).
4. **Validation** (:func:`validation`) on held-out seeds against the acceptance targets
   (:func:`validation_checks`).

Every stage runs as chunks through :func:`scpg.studies.run_chunks` (inline or on
Dask): each finished part of a generation is on disk at once, and a rerun replays the seeded
CMA-ES and reads the finished parts back, so a killed calibration resumes to exactly the record
of an uninterrupted one. ``scpg calibrate`` writes the record (JSON), the front figure and
calibration.md.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from scpg import __version__
from scpg.analysis.bursts import (
    BurstParameters,
    RhythmCriteria,
    burst_frequency_hz,
    detect_bursts,
    merged_onsets,
    rhythm_health,
)
from scpg.model.network import HALF_CENTRE, Network
from scpg.model.presets import PAPER_FREE_PARAMETERS, cpg_ab_network, paper_network
from scpg.sensors.mapping import SensorMapping
from scpg.sensors.schedule import paper_protocol
from scpg.studies import StudyContext, one_dict, rows_of_dicts, run_chunks

#: The search space: weight name -> (low, high) in nA, searched in log space.
SPACE: dict[str, tuple[float, float]] = {
    "w_cross": (0.1, 4.0),
    "w_a_1": (0.5, 200.0),
    "w_b_2": (0.1, 60.0),
    "w_ref_1": (0.1, 60.0),
    "w_ref_2": (0.05, 30.0),
    "w_1_a": (0.5, 200.0),
    "w_1_b": (0.1, 60.0),
    "w_2_a": (0.01, 20.0),
    "w_2_b": (0.01, 20.0),
}

#: Where the search starts (nA): the end of an exploration with this objective (docs/model.md, "How the
#: start was found"). A CMA-ES from the point an earlier search reached (tau_refrac 5 ms, delay 1 ms) left
#: the first 20 Hz of the sweep flat; one-weight scans showed P1 -> B as the lever of the low end and
#: Ref -> P2 as that of the first steps (P2 must answer weak Ref); a CMA-ES of 30 generations of 10 from
#: there and a calibration from its end (trial 75) met every target but the 10 nA caption (CPG_AB alone
#: locks at 10 nA once w_cross > 0.7 nA); w_cross 0.6 and P1 -> B 8.5 nA restore it and keep the low end.
START = (("w_cross", 0.6), ("w_a_1", 119.6285), ("w_b_2", 4.2504), ("w_ref_1", 11.8123), ("w_ref_2", 2.2489),
         ("w_1_a", 60.0425), ("w_1_b", 8.5), ("w_2_a", 0.01), ("w_2_b", 0.0101))


@dataclass(frozen=True)
class Targets:
    """The paper's numbers (Hz) and the acceptance targets of the graded preset."""

    f_ab_2p2na: float = 11.6        # section 3.1.1: CPG_AB alone, A+B bursts per second
    tol_ab_2p2na: float = 1.16      # 10 %
    f_ref0: float = 9.5             # section 3.3, the sweep's low end (Ref 0 Hz)
    f_ref180: float = 14.9          # section 3.3, the sweep's high end (Ref 180 Hz)
    end_tol: float = 0.5            # the ends within 0.5 Hz
    step_min_hz: float = 0.3        # every 20 Hz step of Ref raises the frequency by 0.3-1.2 Hz
    step_max_hz: float = 1.2
    min_r2: float = 0.98            # R² of a straight line through the mean sweep
    f_steps_0v: float = 8.0         # section 3.1.2, "minimum frequencies of 8 Hz" (its figure)
    f_steps_5v: float = 15.0        # section 3.1.2, "maximum frequencies of 15 Hz"
    tol_steps: float = 1.0
    max_sd_40: float = 1.5          # section 3.1: sd below 1.5 Hz from 40 cells per population
    min_role_effect_hz: float = 0.3  # each role the paper names acts by at least this, somewhere
    min_speedup_10na: float = 1.5   # section 3.1.1: at 10 nA "increased oscillation frequency" (counted bursts)


#: The objective's terms and weights. The numbers the paper states and the shape weigh 1 (the steps of
#: the sweep 2); the 5 V steps (read off a figure) and the 10 nA caption (qualitative) 0.5. The roles
#: weigh 1: a set whose P2 -> A, B is vestigial meets the sweep without the paper's mechanism.
WEIGHTS: dict[str, float] = {
    "sweep_low": 1.0, "sweep_high": 1.0, "steps": 2.0, "linearity": 1.0, "ab_2p2na": 1.0,
    "size40_sd": 1.0, "steps_5v": 0.5, "role_1": 1.0, "role_2": 1.0, "ab_10na_faster": 0.5,
}


@dataclass(frozen=True)
class Leg:
    """One CMA-ES run: ``generations`` of the settings' population; ``eight_hz_weight`` weighs the
    0 V steps' distance from 8 Hz (0: the graded preset's leg). ``start``: ``"settings"`` or ``"best"``
    (the best trial of the legs before)."""

    name: str
    generations: int
    eight_hz_weight: float = 0.0
    start: str = "settings"
    sigma: float = 0.08


@dataclass(frozen=True)
class Settings:
    """Sizes of the search and of the validation. Fit, selection and validation seeds never overlap."""

    tau_refrac: float = 5.0         # ms (docs/model.md: fixed, not searched)
    delay: float = 1.0              # ms, every projection
    start: tuple[tuple[str, float], ...] = START
    legs: tuple[Leg, ...] = (Leg("graded", 10, sigma=0.04),
                             Leg("eight-hz", 3, eight_hz_weight=2.0, start="best", sigma=0.15))
    popsize: int = 10
    search_seed: int = 11
    fit_seeds: tuple[int, ...] = tuple(range(1000, 1006))
    size40_seeds: tuple[int, ...] = tuple(range(2000, 2012))
    duration_ms: float = 3000.0
    transient_ms: float = 300.0
    rates_hz: tuple[float, ...] = tuple(float(r) for r in range(0, 181, 20))
    #: The fit keeps a margin inside the acceptance band of each 20 Hz step, and on linearity.
    fit_step_band_hz: tuple[float, float] = (0.38, 1.05)
    fit_min_r2: float = 0.99
    fit_role_margin_hz: float = 0.6
    #: Ref rates (Hz) where the two CPG-side roles are measured in the fit: P2 fires with Ref, P1 without.
    role_rates_hz: tuple[float, ...] = (60.0, 180.0)
    failure_weight: float = 10.0
    #: Candidates per chunk (a chunk is one task on the runner; two workers take two chunks).
    chunk_candidates: int = 5
    fit_criteria: RhythmCriteria = field(default_factory=lambda: RhythmCriteria(min_alternation=0.95,
                                                                                max_gap_ms=300.0))
    #: What a healthy rhythm is in the validation (the acceptance criteria).
    criteria: RhythmCriteria = field(default_factory=RhythmCriteria)
    shortlist: int = 6
    selection_seeds: tuple[int, ...] = tuple(range(40_000, 40_024))
    selection_size40_seeds: tuple[int, ...] = tuple(range(41_000, 41_024))
    ablation_seeds: tuple[int, ...] = tuple(range(60_000, 60_020))
    ablation_rates_hz: tuple[float, ...] = (0.0, 60.0, 120.0, 180.0)
    ablation_tries: int = 3
    validation_seeds: tuple[int, ...] = tuple(range(50_000, 50_200))
    validation_rates_hz: tuple[float, ...] = tuple(float(r) for r in range(0, 181, 20))
    validation_duration_ms: float = 4000.0
    lockup_voltages: tuple[float, ...] = (0.0, 1.0, 2.5, 4.0, 5.0)
    lockup_duration_ms: float = 10000.0
    validation_sizes: tuple[int, ...] = (40, 60, 80, 100)

    @property
    def trials(self) -> int:
        return sum(leg.generations for leg in self.legs) * self.popsize

    @classmethod
    def quick(cls) -> "Settings":
        """A search of seconds, for tests: every stage runs, nothing is meant to be met."""
        return cls(legs=(Leg("graded", 2), Leg("eight-hz", 1, eight_hz_weight=2.0, start="best")), popsize=4,
                   fit_seeds=(1000, 1001), size40_seeds=(2000, 2001, 2002), duration_ms=1200.0,
                   rates_hz=(0.0, 90.0, 180.0), role_rates_hz=(0.0, 180.0), chunk_candidates=2,
                   shortlist=2, selection_seeds=(40_000, 40_001), selection_size40_seeds=(41_000, 41_001),
                   ablation_seeds=(60_000,), ablation_rates_hz=(0.0, 180.0), ablation_tries=2,
                   validation_seeds=(50_000, 50_001), validation_rates_hz=(0.0, 90.0, 180.0),
                   validation_duration_ms=1500.0, lockup_voltages=(0.0, 5.0), lockup_duration_ms=1500.0,
                   validation_sizes=(40,))

    @classmethod
    def from_dict(cls, d: dict) -> "Settings":
        d = dict(d)
        for key in ("criteria", "fit_criteria"):
            if isinstance(d.get(key), dict):
                d[key] = RhythmCriteria(**d[key])
        if "legs" in d:
            d["legs"] = tuple(Leg(**x) if isinstance(x, dict) else x for x in d["legs"])
        if "start" in d:
            d["start"] = tuple(tuple(x) for x in d["start"])
        for key, value in d.items():
            if isinstance(value, list):
                d[key] = tuple(value)
        return cls(**d)

    def to_dict(self) -> dict:
        return json.loads(json.dumps(asdict(self)))

    def fixed(self) -> dict[str, float]:
        """The free parameters that are not searched."""
        return {"tau_refrac": float(self.tau_refrac), "delay": float(self.delay)}


def start_point(source: str) -> tuple[tuple[str, float], ...]:
    """The weights to start a search from: a preset's (``paper``, ``paper-v2``, ``paper-v1``) or those of a
    calibration record file (its ``parameters``), clipped into :data:`SPACE`."""
    from scpg.errors import ConfigError
    from scpg.model.presets import CALIBRATIONS, calibrated_parameters

    if source in CALIBRATIONS:
        params = calibrated_parameters(source)
    else:
        try:
            params = json.loads(Path(source).read_text())["parameters"]
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise ConfigError(f"start = {source!r} is neither a preset nor a calibration record "
                              f"({type(err).__name__}); allowed: {', '.join(CALIBRATIONS)} or a JSON file with "
                              "'parameters'") from None
    missing = [k for k in SPACE if not isinstance(params.get(k), (int, float))]
    if missing:
        raise ConfigError(f"start = {source!r} has no number for {missing[0]}; allowed: a record with every weight "
                          f"of {', '.join(SPACE)}")
    return tuple((k, float(min(hi, max(lo, params[k])))) for k, (lo, hi) in SPACE.items())


# --------------------------------------------------------------------------- measuring

_AB_BURSTS = BurstParameters()


def ab_bursts(spikes):
    """Bursts of A and B only (what every calibration measure reads)."""
    return [detect_bursts(spikes.population(p)[0], spikes.size(p), spikes.duration_ms, _AB_BURSTS)
            for p in HALF_CENTRE]


def interval_frequency_hz(a, b, start_ms: float, stop_ms: float) -> float:
    """A+B bursts per second from the onsets in ``[start_ms, stop_ms)``: (n - 1) / (last - first).

    Finer than counting bursts in a short window (a count moves in steps of 1 / window); the same
    quantity (bursts per second of A and B together). Falls back to the count with under 3 onsets.
    """
    on = merged_onsets(a, b)
    on = on[(on >= start_ms) & (on < stop_ms)]
    if len(on) < 3 or on[-1] <= on[0]:
        return burst_frequency_hz(a, start_ms, stop_ms) + burst_frequency_hz(b, start_ms, stop_ms)
    return float((len(on) - 1) / ((on[-1] - on[0]) * 1e-3))


def measure(result, start_ms: float, criteria: RhythmCriteria, windows=None) -> dict:
    """One run: A+B bursts per second after ``start_ms`` (counted, and from the intervals), health, windows."""
    a, b = ab_bursts(result.spikes)
    stop = result.spikes.duration_ms
    f = burst_frequency_hz(a, start_ms, stop) + burst_frequency_hz(b, start_ms, stop)
    health = rhythm_health(a, b, start_ms, stop, criteria)
    locked = bool(health.tonic or health.silent or health.longest_gap_ms > criteria.max_gap_ms)
    row = {"seed": result.seed, "frequency_hz": f, "interval_hz": interval_frequency_hz(a, b, start_ms, stop),
           "healthy": health.healthy, "locked": locked, "alternation": health.alternation,
           "longest_gap_ms": health.longest_gap_ms}
    if windows:
        row["windows_hz"] = [interval_frequency_hz(a, b, lo, hi) for lo, hi in windows]
    return row


@dataclass(frozen=True)
class Condition:
    """One condition over its seeds: the A+B frequency (counted; Hz) and its spread, the mean from the burst
    intervals, the fractions of healthy and locked runs, the locked seeds and the worst one."""

    mean_hz: float
    sd_hz: float
    min_hz: float
    max_hz: float
    interval_mean_hz: float
    healthy_fraction: float
    locked_fraction: float
    n: int
    locked_seeds: list[int]
    worst_seed: int
    worst_alternation: float
    worst_gap_ms: float

    @classmethod
    def of(cls, rows: list[dict]) -> "Condition":
        """The condition of :func:`measure` rows, one per seed."""
        f = np.array([r["frequency_hz"] for r in rows], float)
        worst = min(rows, key=lambda r: (r["healthy"], r["alternation"], -r["longest_gap_ms"]))
        return cls(float(f.mean()), float(f.std(ddof=1)) if len(f) > 1 else 0.0, float(f.min()), float(f.max()),
                   float(np.mean([r["interval_hz"] for r in rows])), float(np.mean([r["healthy"] for r in rows])),
                   float(np.mean([r["locked"] for r in rows])), len(rows),
                   [int(r["seed"]) for r in rows if r["locked"]], int(worst["seed"]), float(worst["alternation"]),
                   float(worst["longest_gap_ms"]))

    def to_json(self) -> dict:
        return asdict(self)


#: Each process keeps the connection pairs of the seeds it has drawn: a weight change never changes
#: which pairs are connected (scpg.model.connectivity), so a generation re-weights them. At most
#: ``PAIRS_KEPT`` networks' pairs (about 2.4 MB each for the full network) are kept.
_PAIRS: dict = {}
PAIRS_KEPT = 256
#: Networks per engine call in :func:`run_batch`: a generation is cut into calls of this many, so that
#: its synapses (about 5 MB per full network, lowered and re-weighted) stay near 1.3 GB at a time.
BATCH_MEMBERS = 256


def _connections(network: Network, seed: int):
    from scpg.instantiation import RunSeeds, build_connections, with_weights

    shape = tuple((p.pre, p.post, p.probability, network.population(p.pre).size, network.population(p.post).size)
                  for p in network.projections)
    key = (shape, int(seed))
    drawn = _PAIRS.get(key)
    if drawn is None:
        if len(_PAIRS) >= PAIRS_KEPT:
            _PAIRS.clear()
        drawn = _PAIRS[key] = build_connections(network, RunSeeds.from_seed(seed).connectivity)
    return with_weights(drawn, network)


def run_batch(networks: list[Network], seeds: list[int], rates_hz: np.ndarray | None, duration_ms: float):
    """One batched native run of several networks of one description (weights may differ), one per seed.

    ``rates_hz``: (B, steps) Ref rates per member, or None. Every network's spikes are those it has
    alone (the same seed gives the same synapses, voltages and input in any batch).
    """
    from scpg.backends.registry import get_backend

    backend, out = get_backend("native"), []
    for i in range(0, len(networks), BATCH_MEMBERS):
        part = slice(i, i + BATCH_MEMBERS)
        conns = [_connections(net, s) for net, s in zip(networks[part], seeds[part])]
        out += backend.run(networks[0], None, duration_ms, list(seeds[part]), connections=conns,
                           rates_hz=None if rates_hz is None else rates_hz[part])
    return out


def _rates(values, n_steps: int) -> np.ndarray:
    return np.asarray(values, float)[:, None] * np.ones((1, n_steps))


def network(params: dict, settings: Settings, **overrides) -> Network:
    """The full network for one candidate (its weights, the settings' refractory period and delay)."""
    return paper_network(**{**params, **settings.fixed(), **overrides})


def ablated(net: Network, projections) -> Network:
    for pre, post in projections:
        net = net.with_projection(pre, post, weight=0.0)
    return net


#: The paper's four roles and the sign of the frequency change their removal must make somewhere on
#: the sweep (docs/model.md): Ref and P2 raise the rhythm, P1 lowers it. Removing "Ref inhibits 1"
#: frees P1 (slower), "Ref excites 2" and "2 excites CPG_AB" silence P2's push (slower), "1 inhibits
#: CPG_AB" lifts the brake (faster).
PAPER_DIRECTIONS: dict[str, int] = {"Ref inhibits 1": -1, "Ref excites 2": -1, "1 inhibits CPG_AB": +1,
                                    "2 excites CPG_AB": -1}

#: The roles the paper names (section 2.2.2), each with the projections that carry it.
ROLES: dict[str, tuple[tuple[str, str], ...]] = {
    "A excites 1": (("A", "P1"),),
    "B inhibits 2": (("B", "P2"),),
    "Ref inhibits 1": (("Ref", "P1"),),
    "Ref excites 2": (("Ref", "P2"),),
    "1 inhibits CPG_AB": (("P1", "A"), ("P1", "B")),
    "2 excites CPG_AB": (("P2", "A"), ("P2", "B")),
    "A, B inhibit each other": (("A", "B"), ("B", "A")),
    "1, 2 inhibit each other": (("P1", "P2"), ("P2", "P1")),
}

#: Single projections of a role, ablated for information (the paper names the role, not each half).
PARTS: dict[str, tuple[tuple[str, str], ...]] = {
    "(part) 1 inhibits A": (("P1", "A"),),
    "(part) 1 inhibits B": (("P1", "B"),),
    "(part) 2 excites A": (("P2", "A"),),
    "(part) 2 excites B": (("P2", "B"),),
}

#: The paper-steps windows (ms) of 0 V and of 5 V, the first 100 ms of each skipped as transient.
STEPS_0V = ((300.0, 1000.0), (2100.0, 3000.0), (4100.0, 5000.0))
STEPS_5V = ((1100.0, 2000.0), (3100.0, 4000.0))
STEPS_MS = 5000.0


def evaluate_generation(arg: tuple[list[dict], dict, list[int], list[int]]) -> list[dict]:
    """A task: every fit condition of several candidates, as four batched runs; one metrics dict each.

    ``arg`` = ``(candidates' weights, settings as a dict, seeds, 40-cell seeds)``. Conditions: the
    full network at every sweep rate; with P1 -> A, B or P2 -> A, B removed at the role rates; under
    the paper steps; CPG_AB alone (100 cells, 2.2 nA) and at 40 cells.
    """
    cands, s, seeds, seeds40 = arg
    s = Settings.from_dict(s)
    c, t0 = s.fit_criteria, s.transient_ms
    n_steps = int(round(s.duration_ms))
    roles = {"role_1": ROLES["1 inhibits CPG_AB"], "role_2": ROLES["2 excites CPG_AB"]}
    # 1. the sweep and the two CPG-side role ablations, every candidate, one batch
    members, labels = [], []
    for i, p in enumerate(cands):
        base = network(p, s)
        for r in s.rates_hz:
            members += [(base, seed, r) for seed in seeds]
            labels += [(i, "sweep", r)] * len(seeds)
        for role, projections in roles.items():
            net = ablated(base, projections)
            for r in s.role_rates_hz:
                members += [(net, seed, r) for seed in seeds]
                labels += [(i, role, r)] * len(seeds)
    res = run_batch([m[0] for m in members], [m[1] for m in members], _rates([m[2] for m in members], n_steps),
                    s.duration_ms)
    rows: dict = {}
    for (i, kind, r), x in zip(labels, res):
        rows.setdefault((i, kind, r), []).append(measure(x, t0, c))
    # 2. the paper steps
    steps = paper_protocol("paper-steps")
    per = steps.rate_hz_at(np.arange(int(STEPS_MS)) * 1.0)
    nets = [network(p, s) for p in cands for _ in seeds]
    res = run_batch(nets, [seed for _ in cands for seed in seeds], np.broadcast_to(per, (len(nets), len(per))),
                    STEPS_MS)
    steps_rows = [measure(x, t0, c, STEPS_0V + STEPS_5V) for x in res]
    # 3. CPG_AB alone at 100 and 40 cells, and at 10 nA
    ab = {}
    for key, n, i_st, ss in (("100", 100, 2.2, seeds), ("40", 40, 2.2, seeds40), ("10na", 100, 10.0, seeds)):
        nets = [cpg_ab_network(n=n, i_st=i_st, **{**p, **s.fixed()}) for p in cands for _ in ss]
        res = run_batch(nets, [seed for _ in cands for seed in ss], None, s.duration_ms)
        ab[key] = [measure(x, t0, c) for x in res]
    out = []
    k, k40 = len(seeds), len(seeds40)
    for i, p in enumerate(cands):
        sweep = [rows[(i, "sweep", r)] for r in s.rates_hz]
        m = {
            "sweep_hz": [float(np.mean([x["interval_hz"] for x in rs])) for rs in sweep],
            "sweep_sd_hz": [float(np.std([x["interval_hz"] for x in rs])) for rs in sweep],
            "sweep_healthy": [float(np.mean([x["healthy"] for x in rs])) for rs in sweep],
        }
        for role in roles:
            m[role + "_hz"] = [float(np.mean([x["interval_hz"] for x in rows[(i, role, r)]])) for r in s.role_rates_hz]
        st = steps_rows[i * k:(i + 1) * k]
        m["steps_low_hz"] = float(np.mean([np.mean(x["windows_hz"][:3]) for x in st]))
        m["steps_high_hz"] = float(np.mean([np.mean(x["windows_hz"][3:]) for x in st]))
        m["steps_healthy"] = float(np.mean([x["healthy"] for x in st]))
        a100, a40 = ab["100"][i * k:(i + 1) * k], ab["40"][i * k40:(i + 1) * k40]
        m["ab_hz"] = float(np.mean([x["interval_hz"] for x in a100]))
        m["ab_10na_hz"] = float(np.mean([x["frequency_hz"] for x in ab["10na"][i * k:(i + 1) * k]]))
        m["ab_healthy"] = float(np.mean([x["healthy"] for x in a100]))
        m["ab40_sd_hz"] = float(np.std([x["interval_hz"] for x in a40], ddof=1)) if k40 > 1 else 0.0
        m["ab40_healthy"] = float(np.mean([x["healthy"] for x in a40]))
        out.append(m)
    return out


def r_squared(x, y) -> float:
    """R² of the least-squares line through ``(x, y)``."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ss = float(np.sum((y - y.mean()) ** 2))
    if ss == 0.0:
        return 0.0
    slope, icept = np.polyfit(x, y, 1)
    return 1.0 - float(np.sum((y - (slope * x + icept)) ** 2)) / ss


def role_effect(intact: list[float], removed: list[float], direction: int) -> float:
    """The largest change (Hz) that removing a role makes in the paper's ``direction`` (+1 faster, -1 slower)."""
    return float(max(direction * (b - a) for a, b in zip(intact, removed)))


def graded_errors(m: dict, s: Settings, t: Targets = Targets()) -> dict[str, float]:
    """Each term of the objective in units of its tolerance (|e| <= 1: within the fit's band)."""
    f = np.asarray(m["sweep_hz"])
    lo, hi = s.fit_step_band_hz
    steps = np.diff(f)
    step_err = (np.maximum(0.0, lo - steps) + np.maximum(0.0, steps - hi)) / 0.3
    intact = [f[list(s.rates_hz).index(r)] for r in s.role_rates_hz]
    e = {
        "sweep_low": (f[0] - t.f_ref0) / t.end_tol,
        "sweep_high": (f[-1] - t.f_ref180) / t.end_tol,
        "steps": float(np.sqrt(np.mean(step_err ** 2))) if len(steps) else 0.0,
        "linearity": max(0.0, s.fit_min_r2 - r_squared(s.rates_hz, f)) / 0.02,
        "ab_2p2na": (m["ab_hz"] - t.f_ab_2p2na) / t.tol_ab_2p2na,
        "size40_sd": max(0.0, m["ab40_sd_hz"] - 1.0) / 0.5,
        "steps_5v": (m["steps_high_hz"] - t.f_steps_5v) / t.tol_steps,
        "ab_10na_faster": max(0.0, t.min_speedup_10na * m["ab_hz"] - m["ab_10na_hz"]) / 2.0,
        "role_1": max(0.0, s.fit_role_margin_hz - role_effect(intact, m["role_1_hz"], +1)) / 0.3,
        "role_2": max(0.0, s.fit_role_margin_hz - role_effect(intact, m["role_2_hz"], -1)) / 0.3,
    }
    return {k: float(v) for k, v in e.items()}


@dataclass(frozen=True)
class Score:
    """A candidate's score: each term of the objective in tolerances (``errors``), ``graded_error`` (their
    weighted RMS), ``failure`` (the worst unhealthy fraction) and ``eight_hz_error`` (the 0 V steps'
    distance from 8 Hz, in tolerances)."""

    errors: dict[str, float]
    graded_error: float
    failure: float
    eight_hz_error: float

    def to_json(self) -> dict:
        return asdict(self)

    @classmethod
    def from_json(cls, d: dict) -> "Score":
        return cls(d["errors"], d["graded_error"], d["failure"], d["eight_hz_error"])


@dataclass(frozen=True)
class Trial:
    """One candidate the search tried: its weights (nA), fit metrics and :class:`Score`, and where the
    search made it (``trial`` number, ``leg``, ``generation``; None for a candidate scored again)."""

    params: dict | None
    metrics: dict | None
    score: Score
    trial: int | None = None
    leg: str | None = None
    generation: int | None = None

    @property
    def graded_error(self) -> float:
        return self.score.graded_error

    @property
    def failure(self) -> float:
        return self.score.failure

    @property
    def eight_hz_error(self) -> float:
        return self.score.eight_hz_error

    @property
    def errors(self) -> dict[str, float]:
        return self.score.errors

    def to_json(self) -> dict:
        """The record's ``trials`` entry."""
        return {"trial": self.trial, "leg": self.leg, "generation": self.generation, "graded_error": self.graded_error,
                "failure": self.failure, "eight_hz_error": self.eight_hz_error, "errors": self.errors}

    def front_json(self) -> dict:
        """The record's ``pareto_front`` entry."""
        return {"trial": self.trial, "leg": self.leg, "graded_error": self.graded_error, "failure": self.failure,
                "eight_hz_error": self.eight_hz_error, "errors": self.errors,
                "steps_low_hz": self.metrics["steps_low_hz"], "sweep_hz": self.metrics["sweep_hz"],
                "params": self.params}

    @classmethod
    def from_json(cls, d: dict) -> "Trial":
        """A ``trials`` or ``pareto_front`` entry read back (without what the entry does not keep)."""
        metrics = {k: d[k] for k in ("steps_low_hz", "sweep_hz") if k in d} or None   # what a front entry keeps
        return cls(d.get("params"), metrics, Score.from_json(d), d.get("trial"), d.get("leg"), d.get("generation"))


def score(m: dict, s: Settings, t: Targets = Targets()) -> Score:
    """The :class:`Score` of fit metrics ``m``."""
    e = graded_errors(m, s, t)
    graded = math.sqrt(sum(WEIGHTS[k] * v * v for k, v in e.items()) / sum(WEIGHTS.values()))
    healthy = m["sweep_healthy"] + [m["steps_healthy"], m["ab_healthy"], m["ab40_healthy"]]
    return Score(e, float(graded), float(1.0 - min(healthy)), float((m["steps_low_hz"] - t.f_steps_0v) / t.tol_steps))


def scalar(rec: Score | Trial, s: Settings, leg: Leg | None = None) -> float:
    """What a leg's CMA-ES minimises: ``graded_error + failure_weight * failure (+ w8 * |eight_hz_error|)``."""
    w8 = 0.0 if leg is None else leg.eight_hz_weight
    return rec.graded_error + s.failure_weight * rec.failure + w8 * abs(rec.eight_hz_error)


# --------------------------------------------------------------------------- searching

def encode(params: dict) -> np.ndarray:
    """Weights -> the unit cube of :data:`SPACE` (log space)."""
    return np.clip(np.array([math.log(params[k] / lo) / math.log(hi / lo) for k, (lo, hi) in SPACE.items()]), 0, 1)


def decode(x) -> dict:
    """The unit cube -> weights in nA (rounded to 4 significant decimals)."""
    return {k: round(lo * (hi / lo) ** float(u), 4)
            for u, (k, (lo, hi)) in zip(np.clip(np.asarray(x, float), 0.0, 1.0), SPACE.items())}


def _fingerprint(settings: Settings, *extra) -> str:
    text = repr((settings.to_dict(), SPACE, WEIGHTS, asdict(Targets()), extra))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _score_candidates(name: str, params: list[dict], settings: Settings, seeds, seeds40, ctx: StudyContext,
                      prefix: str) -> list[Trial]:
    """Score ``params`` in chunks of ``chunk_candidates`` (one runner task each); records in order."""
    s = settings.to_dict()
    k = settings.chunk_candidates
    parts = [params[i:i + k] for i in range(0, len(params), k)]
    tasks = [(f"{prefix}-part{j}", evaluate_generation, (part, s, list(seeds), list(seeds40)))
             for j, part in enumerate(parts)]
    done = run_chunks(name, _fingerprint(settings, name), tasks, ctx, rows_of_dicts)
    return [Trial(p, m, score(m, settings)) for p, m in zip(params, [m for d in done for m in d])]


def search(settings: Settings, ctx: StudyContext, say: Callable[[str], None]) -> list[Trial]:
    """Every leg's CMA-ES, generation by generation; returns every trial's record."""
    import cma

    records: list[Trial] = []
    for k, leg in enumerate(settings.legs):
        if leg.start == "best" and records:
            x0 = encode(min(records, key=lambda r: scalar(r, settings)).params)
        else:
            x0 = encode(dict(settings.start))
        es = cma.CMAEvolutionStrategy(list(x0), leg.sigma, {"seed": settings.search_seed + k, "verbose": -9,
                                                            "popsize": settings.popsize, "bounds": [0.0, 1.0]})
        for g in range(leg.generations):
            xs = es.ask()
            params = [decode(x) for x in xs]
            recs = _score_candidates("calibrate", params, settings, settings.fit_seeds, settings.size40_seeds,
                                     ctx, f"{leg.name}-gen{g:03d}")
            es.tell(xs, [scalar(r, settings, leg) for r in recs])
            n0 = len(records)
            records += [replace(r, trial=n0 + j, leg=leg.name, generation=g) for j, r in enumerate(recs)]
            best = min((r for r in records if r.leg == leg.name), key=lambda r: scalar(r, settings, leg))
            say(f"{leg.name} generation {g + 1}/{leg.generations}: best trial {best.trial}: graded error "
                f"{best.graded_error:.3f}, failure {best.failure:.3f}, 0 V steps "
                f"{best.metrics['steps_low_hz']:.2f} Hz")
    return records


def pareto_front(records: list[Trial], s: Settings | None = None) -> list[Trial]:
    """The trials no other trial beats on both (graded error + failure penalty, |8 Hz error|), by the first."""
    s = s or Settings()

    def key(r):
        return scalar(r, s), abs(r.eight_hz_error)

    keys = [key(r) for r in records]
    front = [r for r, (a, b) in zip(records, keys)
             if not any(x <= a and y <= b and (x < a or y < b) for x, y in keys)]
    return sorted(front, key=key)


# --------------------------------------------------------------------------- ablation and validation

@dataclass(frozen=True)
class AblationRow:
    """CPG_AB with one role's (or part's) projections removed: its frequency at each Ref rate (Hz, from the
    burst intervals), the healthy fraction there, the change against the intact network, and for a role
    of :data:`PAPER_DIRECTIONS` the paper's direction and the largest change in it (``effect_hz``)."""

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
    each row of a role in :data:`PAPER_DIRECTIONS` has ``effect_hz``, the largest change in the
    paper's direction.
    """
    seeds = list(settings.ablation_seeds if seeds is None else seeds)
    rates = list(settings.ablation_rates_hz if rates_hz is None else rates_hz)
    n_steps = int(round(settings.duration_ms))
    base = network(params, settings)
    variants = [("nothing", "intact", base)] + [
        (name, kind, ablated(base, projections))
        for kind, table in (("role", ROLES), ("part", PARTS)) for name, projections in table.items()]
    members = [(net, seed, r) for _, _, net in variants for r in rates for seed in seeds]
    res = run_batch([m[0] for m in members], [m[1] for m in members], _rates([m[2] for m in members], n_steps),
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
        d = PAPER_DIRECTIONS.get(name)
        rows.append(AblationRow(name, kind, f, healthy, delta, None if d is None else "faster" if d > 0 else "slower",
                                None if d is None else max(d * delta[r] for r in rates)))
    return rows


def roles_act(rows: list[AblationRow], t: Targets = Targets()) -> bool:
    """Every role of :data:`PAPER_DIRECTIONS` changes the frequency by ``min_role_effect_hz`` in its direction."""
    effects = [r.effect_hz for r in rows if r.effect_hz is not None]
    return len(effects) == len(PAPER_DIRECTIONS) and min(effects) >= t.min_role_effect_hz


def _validation_task(arg) -> dict:
    """A task: one validation condition on the held-out seeds."""
    kind, params, value, s = arg
    s = Settings.from_dict(s)
    c, t0, seeds = s.criteria, s.transient_ms, list(s.validation_seeds)
    net = network(params, s)
    if kind in ("rate", "voltage"):
        rate = value if kind == "rate" else SensorMapping().rate_hz(value)
        dur = s.validation_duration_ms if kind == "rate" else s.lockup_duration_ms
        res = run_batch([net] * len(seeds), seeds, _rates([rate] * len(seeds), int(round(dur))), dur)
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
        f"the paper's four roles act by >= {t.min_role_effect_hz:g} Hz": roles_act(ablation_rows, t),
        f"CPG_AB alone at 10 nA >= {t.min_speedup_10na:g} x as fast as at 2.2 nA": 100 in sizes
        and v["cpg_ab_10na"]["mean_hz"] >= t.min_speedup_10na * sizes[100]["mean_hz"],
    }


# --------------------------------------------------------------------------- the whole calibration

def choose(records: list[Trial], settings: Settings, ctx: StudyContext,
           say: Callable[[str], None]) -> tuple[Trial, list[AblationRow], list[dict]]:
    """The preset: the graded leg's ``shortlist`` best trials scored again on the selection seeds; in that
    order, the first whose four roles act (:func:`ablation`, :func:`roles_act`), else the best.

    Returns the chosen trial's record, its ablation rows, and the selection table.
    """
    graded = [r for r in records if r.leg == settings.legs[0].name]
    shortlist = sorted(graded, key=lambda r: scalar(r, settings))[: settings.shortlist]
    again = _score_candidates("calibrate-selection", [r.params for r in shortlist], settings,
                              settings.selection_seeds, settings.selection_size40_seeds, ctx.under("selection"),
                              "select")
    table = sorted(({"trial": r.trial, "fit_graded_error": r.graded_error, "fit_failure": r.failure,
                     "graded_error": x.graded_error, "failure": x.failure, "errors": x.errors,
                     "eight_hz_error": x.eight_hz_error, "scalar": scalar(x, settings)}
                    for r, x in zip(shortlist, again)), key=lambda t: t["scalar"])
    by_trial = {r.trial: r for r in records}
    chosen = None
    for row in table[: settings.ablation_tries]:
        rec = by_trial[row["trial"]]
        rows = _ablation_chunk(rec.params, settings, ctx)
        row["role_effects_hz"] = {r.removed: r.effect_hz for r in rows if r.effect_hz is not None}
        say(f"trial {rec.trial}: on the selection seeds graded error {row['graded_error']:.3f}, failure "
            f"{row['failure']:.3f}; smallest role effect {min(row['role_effects_hz'].values()):.2f} Hz")
        if chosen is None:
            chosen = (rec, rows)
        if roles_act(rows):
            chosen = (rec, rows)
            break
    return chosen[0], chosen[1], table


def _ablation_task(arg) -> list[dict]:
    params, s = arg
    return [row.to_json() for row in ablation(params, Settings.from_dict(s))]


def _ablation_chunk(params: dict, settings: Settings, ctx: StudyContext) -> list[AblationRow]:
    key = hashlib.sha256(repr(sorted(params.items())).encode()).hexdigest()[:12]
    rows = run_chunks("calibrate-ablation", _fingerprint(settings, "ablation"),
                      [(f"ablation-{key}", _ablation_task, (params, settings.to_dict()))],
                      ctx.under("ablation"), rows_of_dicts)[0]
    return [AblationRow.from_json(d) for d in rows]


def calibrate(settings: Settings = Settings(), work: str | Path = "out/calibration.work", scheduler: str = "inline",
              workers: int | None = None, progress: bool = True,
              say: Callable[[str], None] | None = None) -> dict:
    """Search, choose, ablate and validate; returns the record that ``scpg calibrate`` saves."""
    say = say or (lambda msg: None)
    with StudyContext(Path(work), scheduler, workers, progress).connected() as ctx:
        records = search(settings, ctx, say)
        chosen, ablation_rows, selection = choose(records, settings, ctx, say)
        params = {**{k: chosen.params[k] for k in SPACE}, **settings.fixed()}
        say("validating on held-out seeds")
        valid = validation(params, settings, ctx)
    front = pareto_front(records, settings)
    return {
        "parameters": {k: params[k] for k in PAPER_FREE_PARAMETERS},
        "chosen_trial": chosen.trial,
        "fit": {"metrics": chosen.metrics, **chosen.score.to_json()},
        "selection": selection,
        "validation": valid,
        "checks": validation_checks(valid, ablation_rows),
        "ablation": [r.to_json() for r in ablation_rows],
        "pareto_front": [r.front_json() for r in front],
        "trials": [r.to_json() for r in records],
        "space": {k: list(v) for k, v in SPACE.items()},
        "weights": dict(WEIGHTS),
        "settings": settings.to_dict(),
        "targets": asdict(Targets()),
        "optimiser": "cma CMAEvolutionStrategy (two legs: graded, eight-hz)",
        "scpg_version": __version__,
        "command": "scpg calibrate",
    }


def plot_front(record: dict, path: Path) -> None:
    """The trade-off (graded error against the 0 V steps' distance from 8 Hz), and the front's sweeps."""
    from scpg.plotting import figure, save_figure

    trials = [Trial.from_json(d) for d in record["trials"]]
    front = [Trial.from_json(d) for d in record["pareto_front"]]
    s = Settings.from_dict(record["settings"])
    fig, (ax, ax2) = figure(1, 2, figsize=(12, 4.6))
    for leg, colour in zip([leg.name for leg in s.legs], ("tab:blue", "tab:orange", "tab:green")):
        sel = [t for t in trials if t.leg == leg]
        ax.scatter([scalar(t, s) for t in sel], [abs(t.eight_hz_error) for t in sel], s=8, c=colour,
                   alpha=0.6, label=f"{leg} leg")
    ax.plot([scalar(t, s) for t in front], [abs(t.eight_hz_error) for t in front], "o-", color="tab:red", ms=4,
            label="Pareto front")
    chosen = next(t for t in trials if t.trial == record["chosen_trial"])
    ax.plot([scalar(chosen, s)], [abs(chosen.eight_hz_error)], "*", color="k", ms=14, label="preset")
    ax.set_xscale("log")
    ax.set_xlabel("graded error + failure penalty (RMS, in tolerances)")
    ax.set_ylabel("|0 V steps - 8 Hz| (Hz)")
    ax.set_title(f"{len(trials)} trials of CMA-ES")
    ax.legend(fontsize=8)
    for t in front:
        ax2.plot(s.rates_hz, t.metrics["sweep_hz"], "-", lw=1, alpha=0.7,
                 label=f"trial {t.trial} (0 V steps {t.metrics['steps_low_hz']:.1f} Hz)")
    v = record["validation"]
    ax2.plot([float(r) for r in v["sweep"]], [c["mean_hz"] for c in v["sweep"].values()], "k-o", lw=2, ms=4,
             label=f"preset, {v['n_seeds']} held-out seeds")
    ax2.set_xlabel("Ref rate (Hz)")
    ax2.set_ylabel("CPG frequency (Hz)")
    ax2.set_title("sweeps along the front (fit seeds) and the preset")
    ax2.legend(fontsize=6)
    save_figure(fig, path)


def write_markdown(record: dict, path: Path) -> None:
    """The validation, the selection, the ablation and the front as tables (docs/model.md quotes them)."""
    v = record["validation"]
    lines = [f"# Calibration of the `paper` preset (trial {record['chosen_trial']})", "",
             "Parameters: " + ", ".join(f"`{k}` = {x:g}" for k, x in record["parameters"].items()), "",
             f"## Validation on {v['n_seeds']} held-out seeds ({v['seeds'][0]}–{v['seeds'][1]})", "",
             "| condition | mean Hz | step Hz | sd | min | max | healthy | locked | worst seed (alternation, "
             "longest gap ms) |", "|---|---:|---:|---:|---:|---:|---:|---:|---|"]

    def row(name, c, step=""):
        lines.append(f"| {name} | {c['mean_hz']:.2f} | {step} | {c['sd_hz']:.2f} | {c['min_hz']:.2f} | "
                     f"{c['max_hz']:.2f} | {100 * c['healthy_fraction']:.1f} % | {100 * c['locked_fraction']:.1f} % "
                     f"| {c['worst_seed']} ({c['worst_alternation']:.2f}, {c['worst_gap_ms']:.0f}) |")

    steps = [""] + [f"{d:+.2f}" for d in v["sweep_steps_hz"]]
    for (r, c), d in zip(v["sweep"].items(), steps):
        row(f"Ref {r} Hz", c, d)
    lines += ["", f"R² of a straight line through the mean sweep: {v['sweep_r2']:.4f}.", ""]
    lines += ["| held 10 s | mean Hz | step Hz | sd | min | max | healthy | locked | worst seed |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for volt, c in v["hold"].items():
        row(f"{volt} V ({c['ref_rate_hz']:.0f} Hz)", c)
    row(f"paper steps (0 V {v['steps']['low_hz']:.2f} Hz, 5 V {v['steps']['high_hz']:.2f} Hz)", v["steps"])
    lines += ["", "| CPG_AB alone | mean Hz | | sd | min | max | healthy | locked | worst seed |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for n, c in v["cpg_ab"].items():
        row(f"{n} cells, 2.2 nA", c)
    row("100 cells, 10 nA", v["cpg_ab_10na"])
    lines += ["", "## Targets", ""] + [f"- {'met' if ok else '**not met**'}: {name}"
                                        for name, ok in record["checks"].items()]
    s = record["settings"]
    lines += ["", f"## Selection: the {len(record['selection'])} best trials of the graded leg scored again on "
              f"{len(s['selection_seeds'])} other seeds", "",
              "| trial | fit: graded error | fit: failure | selection: graded error | selection: failure | "
              "smallest role effect (Hz) |", "|---:|---:|---:|---:|---:|---:|"]
    for t in record["selection"]:
        eff = t.get("role_effects_hz")
        lines.append(f"| {t['trial']} | {t['fit_graded_error']:.3f} | {t['fit_failure']:.3f} | "
                     f"{t['graded_error']:.3f} | {t['failure']:.3f} | {'' if not eff else f'{min(eff.values()):.2f}'} |")
    ablation_rows = [AblationRow.from_json(d) for d in record["ablation"]]
    rates = list(ablation_rows[0].frequency_hz)
    lines += ["", f"## Ablation ({len(s['ablation_seeds'])} other seeds; each role's projections removed; "
              "Hz from the burst intervals)", "",
              "| removed | " + " | ".join(f"Ref {r:g} Hz" for r in rates) + " | paper's direction | effect Hz |",
              "|---|" + "---:|" * len(rates) + "---|---:|"]
    for r in ablation_rows:
        cells = [f"{r.frequency_hz[q]:.2f}" + ("" if r.kind == "intact" else f" ({r.delta_hz[q]:+.2f})")
                 for q in rates]
        lines.append(f"| {r.removed} | " + " | ".join(cells) + f" | {r.direction or ''} | "
                     + (f"{r.effect_hz:.2f}" if r.effect_hz is not None else "") + " |")
    lines += ["", "## Pareto front: graded error against the 0 V steps' 8 Hz", "",
              "| trial | leg | graded error | failure | 0 V steps Hz | Ref 0 Hz | Ref 180 Hz | worst term |",
              "|---:|---|---:|---:|---:|---:|---:|---|"]
    for t in record["pareto_front"]:
        worst = max(t["errors"], key=lambda k: abs(t["errors"][k]))
        lines.append(f"| {t['trial']} | {t['leg']} | {t['graded_error']:.3f} | {t['failure']:.3f} | "
                     f"{t['steps_low_hz']:.2f} | {t['sweep_hz'][0]:.2f} | {t['sweep_hz'][-1]:.2f} | "
                     f"{worst} {t['errors'][worst]:+.2f} |")
    path.write_text("\n".join(lines) + "\n")


def save(record: dict, path: str | Path) -> None:
    from scpg.outputs import write_atomic

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    write_atomic(Path(path), json.dumps(record, indent=1) + "\n")
