"""The calibration's objective: batched native runs of a generation, what is measured of them, and the score.

Each process keeps the connection pairs of the seeds it has drawn (:func:`_connections`): a weight change never
changes which pairs are connected, so a generation re-weights them."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from scpg.analysis.bursts import (
    BurstParameters,
    RhythmCriteria,
    burst_frequency_hz,
    detect_bursts,
    merged_onsets,
    rhythm_health,
)
from scpg.experiments.calibration.settings import WEIGHTS, Leg, Settings, Targets
from scpg.model.network import HALF_CENTRE, Network
from scpg.model.presets import cpg_ab_network, paper_network
from scpg.records import from_json, to_json
from scpg.sensors.schedule import paper_protocol

_AB_BURSTS = BurstParameters()


def ab_bursts(spikes):
    """Bursts of A and B only (what every calibration measure reads)."""
    return [detect_bursts(spikes.population(p)[0], spikes.size(p), spikes.duration_ms, _AB_BURSTS)
            for p in HALF_CENTRE]


def shortfall(row: dict, criteria: RhythmCriteria) -> float:
    """How far a measured run (:func:`measure`'s row) is from failing: 0 at perfect alternation, 1 at the
    acceptance alternation or below, or locked (tonic, silent, or a gap past the criteria's)."""
    if row["locked"]:
        return 1.0
    return float(min(1.0, max(0.0, (1.0 - row["alternation"]) / (1.0 - criteria.min_alternation))))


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
    from scpg.instantiation import run_connections, with_weights

    shape = tuple((p.pre, p.post, p.probability, network.population(p.pre).size, network.population(p.post).size)
                  for p in network.projections)
    key = (shape, int(seed))
    drawn = _PAIRS.get(key)
    if drawn is None:
        if len(_PAIRS) >= PAIRS_KEPT:
            _PAIRS.clear()
        drawn = _PAIRS[key] = run_connections(network, seed)
    return with_weights(drawn, network)


def run_batch(networks: list[Network], seeds: list[int], rates_hz: np.ndarray | None, duration_ms: float,
              mismatch=None):
    """One batched native run of several networks of one description (weights may differ), one per seed.

    ``rates_hz``: (B, steps) Ref rates per member, or None. Every network's spikes are those it has
    alone (the same seed gives the same synapses, voltages and input in any batch). ``mismatch``: each
    seed's device mismatch (:class:`~scpg.model.mismatch.Mismatch`), or None.
    """
    from scpg.backends.registry import get_backend

    # the native engine's batch, which takes a rate per network (``rates_hz``) beside the Backend protocol's
    backend: Any = get_backend("native")
    out: list = []
    for i in range(0, len(networks), BATCH_MEMBERS):
        part = slice(i, i + BATCH_MEMBERS)
        conns = [_connections(net, s) for net, s in zip(networks[part], seeds[part])]
        out += backend.run(networks[0], None, duration_ms, list(seeds[part]), connections=conns,
                           rates_hz=None if rates_hz is None else rates_hz[part], mismatch=mismatch)
    return out


def run_emulated(backend: str, net: Network, seeds: list[int], rate_hz: float, duration_ms: float):
    """Runs of an integer engine (``spinnaker-emulated``, ``loihi-emulated``) at a constant Ref rate (Hz), one per
    seed, on the seeds' own synapses (drawn once per process, as :func:`run_batch`'s)."""
    from scpg.backends.registry import get_backend
    from scpg.sensors.schedule import constant

    return get_backend(backend).run(net, constant(float(rate_hz), "Hz"), duration_ms, list(seeds),
                                    connections=[_connections(net, s) for s in seeds])


def rates_per_step(values, n_steps: int) -> np.ndarray:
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

#: How each role's removal is read (docs/model.md, "Every role acts"): ``faster``/``slower``, the largest change
#: in that direction over the rates; ``narrower``, the sweep's range shrinking (the lowest rate faster or the
#: highest slower: in each regime the pair's loser comes up).
ROLE_EFFECTS: dict[str, str] = {
    "A excites 1": "faster",          # P1 loses its drive from A: its brake on CPG_AB lifts
    "B inhibits 2": "faster",         # P2 is no longer held down during B's bursts: more push
    "Ref inhibits 1": "slower",       # P1 is freed at high Ref: it brakes
    "Ref excites 2": "slower",        # P2 loses its drive: no push
    "1 inhibits CPG_AB": "faster",    # the brake itself
    "2 excites CPG_AB": "slower",     # the push itself
    "A, B inhibit each other": "faster",   # each burst holds the other side down: without it they switch sooner
    "1, 2 inhibit each other": "narrower",
}


def role_reading_effect(reading: str, intact: list[float], removed: list[float]) -> float:
    """The effect (Hz) of a removal read as :data:`ROLE_EFFECTS` says, from the intact and removed frequencies
    (Hz) at the same rising Ref rates."""
    delta = [b - a for a, b in zip(intact, removed)]
    if reading == "faster":
        return float(max(delta))
    if reading == "slower":
        return float(max(-d for d in delta))
    if reading == "narrower":
        return float(max(delta[0], -delta[-1]))
    raise ValueError(f"reading = {reading!r}; allowed: faster, slower, narrower")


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
    cands, settings, seeds, seeds40 = arg
    s = Settings.from_dict(settings)
    c, t0 = s.fit_criteria, s.transient_ms
    n_steps = int(round(s.duration_ms))
    roles = {"role_1": ROLES["1 inhibits CPG_AB"], "role_2": ROLES["2 excites CPG_AB"],
             "role_b2": ROLES["B inhibits 2"], "role_12": ROLES["1, 2 inhibit each other"]}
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
    res = run_batch([m[0] for m in members], [m[1] for m in members], rates_per_step([m[2] for m in members], n_steps),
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
    # 4. under device mismatch, every candidate, one batch
    members = [(network(p, s), seed, r) for p in cands for r in s.mismatch_rates_hz for seed in seeds]
    res = run_batch([m[0] for m in members], [m[1] for m in members], rates_per_step([m[2] for m in members], n_steps),
                    s.duration_ms, mismatch=s.mismatch)
    mm = [measure(x, t0, c) for x in res]
    # 5. the emulations: the full network at the emulation rates, SpiNNaker's CPG_AB alone
    emu: dict = {}
    for i, p in enumerate(cands):
        for name in s.emulations:
            for r in s.emulation_rates_hz:
                emu[(i, name, r)] = [measure(x, t0, c) for x in run_emulated(name, network(p, s), seeds, r,
                                                                            s.duration_ms)]
        emu[(i, "ab")] = [measure(x, t0, c) for x in run_emulated(
            "spinnaker-emulated", cpg_ab_network(n=100, i_st=2.2, **{**p, **s.fixed()}), seeds, 0.0, s.duration_ms)]
    out = []
    k, k40 = len(seeds), len(seeds40)
    for i, p in enumerate(cands):
        sweep = [rows[(i, "sweep", r)] for r in s.rates_hz]
        m: dict[str, float | list[float]] = {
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
        n_mm = len(s.mismatch_rates_hz) * k
        mine = mm[i * n_mm:(i + 1) * n_mm]
        m["mismatch_hz"] = [float(np.mean([x["interval_hz"] for x in mine[j * k:(j + 1) * k]]))
                            for j in range(len(s.mismatch_rates_hz))]
        m["mismatch_healthy"] = [float(np.mean([x["healthy"] for x in mine[j * k:(j + 1) * k]]))
                                 for j in range(len(s.mismatch_rates_hz))]
        for name in s.emulations:
            m[f"{name}_hz"] = [float(np.mean([x["interval_hz"] for x in emu[(i, name, r)]])) for r in s.emulation_rates_hz]
            m[f"{name}_healthy"] = [float(np.mean([x["healthy"] for x in emu[(i, name, r)]]))
                                    for r in s.emulation_rates_hz]
        if s.failure_term == "margin":      # the numerics' mean shortfalls (acceptance criteria, the fit's runs)
            m["sweep_margin"] = [float(np.mean([shortfall(x, s.criteria) for x in rs])) for rs in sweep]
            m["steps_margin"] = float(np.mean([shortfall(x, s.criteria) for x in st]))
            for name in s.emulations:
                m[f"{name}_margin"] = [float(np.mean([shortfall(x, s.criteria) for x in emu[(i, name, r)]]))
                                       for r in s.emulation_rates_hz]
        m["spinnaker_ab_hz"] = float(np.mean([x["interval_hz"] for x in emu[(i, "ab")]]))
        m["spinnaker_ab_healthy"] = float(np.mean([x["healthy"] for x in emu[(i, "ab")]]))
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
    if "spinnaker_ab_hz" in m:     # the hardware terms (records before paper-v4 have none)
        lo_ab, hi_ab = s.fit_spinnaker_ab_band_hz
        mm_steps = np.diff(m["mismatch_hz"])
        e.update({
            "role_b2": max(0.0, s.fit_role_margin_hz - role_effect(intact, m["role_b2_hz"], +1)) / 0.3,
            "role_12": max(0.0, s.fit_role_margin_hz
                           - role_reading_effect("narrower", intact, m["role_12_hz"])) / 0.3,
            "ab_spinnaker": (max(0.0, lo_ab - m["spinnaker_ab_hz"]) + max(0.0, m["spinnaker_ab_hz"] - hi_ab)) / 0.3,
            "mismatch_rising": float(np.sum(np.maximum(0.0, s.fit_mismatch_step_hz - mm_steps))) / 0.3,
            "mismatch_healthy": (1.0 - float(np.mean(m["mismatch_healthy"]))) / 0.05,
        })
    return {k: float(v) for k, v in e.items()}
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
        return to_json(self)

    @classmethod
    def from_json(cls, d: dict) -> "Score":
        """A score from a record's entry (which may hold more than the score's fields)."""
        return from_json(cls, {f: d[f] for f in ("errors", "graded_error", "failure", "eight_hz_error")})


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
    graded = math.sqrt(sum(WEIGHTS[k] * v * v for k, v in e.items()) / sum(WEIGHTS[k] for k in e))
    if s.failure_term == "margin":
        short = m["sweep_margin"] + [m["steps_margin"], 1.0 - m["ab_healthy"], 1.0 - m["spinnaker_ab_healthy"]]
        failure = max(short + [x for name in s.emulations for x in m[f"{name}_margin"]])
    else:
        healthy = m["sweep_healthy"] + [m["steps_healthy"], m["ab_healthy"], m["ab40_healthy"]]
        if "spinnaker_ab_hz" in m:    # the emulations count as the float runs do (mismatch is a graded term)
            healthy += [h for name in s.emulations for h in m[f"{name}_healthy"]] + [m["spinnaker_ab_healthy"]]
        failure = 1.0 - min(healthy)
    return Score(e, float(graded), float(failure), float((m["steps_low_hz"] - t.f_steps_0v) / t.tol_steps))


def scalar(rec: Score | Trial, s: Settings, leg: Leg | None = None) -> float:
    """What a leg's CMA-ES minimises: ``graded_error + failure_weight * failure (+ w8 * |eight_hz_error|)``."""
    w8 = 0.0 if leg is None else leg.eight_hz_weight
    return rec.graded_error + s.failure_weight * rec.failure + w8 * abs(rec.eight_hz_error)


# --------------------------------------------------------------------------- searching
