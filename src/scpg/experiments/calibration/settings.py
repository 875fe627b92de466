"""The calibration's search space, targets and settings (:class:`Settings`, :class:`Targets`, the start)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from scpg.analysis.bursts import (
    RhythmCriteria,
)
from scpg.model.mismatch import Mismatch
from scpg.records import from_json, to_json

#: The search space: weight name -> (low, high) in nA, searched in log space. A<->B from 0.8 nA: CPG_AB alone
#: depends on it alone among the free weights, and below 0.8 nA the SpiNNaker emulation runs CPG_AB alone
#: above 12.8 Hz (the bar is 13.0; paper-v3's 0.58 nA gives 13.4 Hz): docs/model.md, "The hardware's bars".
SPACE: dict[str, tuple[float, float]] = {
    "w_cross": (0.8, 4.0),
    "w_12": (0.1, 30.0),
    "w_a_1": (0.5, 200.0),
    "w_b_2": (0.1, 300.0),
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
#: The graded preset (paper-v3) searched from START_V3. The hardware-robust one starts where a first search with
#: this objective ended, one weight moved by hand. That search started from paper-v3's weights with A<->B at
#: 0.85 nA (SpiNNaker's CPG_AB alone below 13 Hz needs >= 0.75 nA), P1<->P2 untied at 3 nA, B -> P2 at 120 nA
#: and Ref -> P2 at 3.6 nA (one-weight scans, 6 seeds: B -> 2 is inert below about 60 nA and acts by 1.1 Hz at
#: 120 nA; P1<->P2 acts by 0.8 Hz at 3 nA); its chosen trial (14) missed the top (14.29 Hz on the held-out
#: seeds) and R² (0.979), and a scan of Ref -> P2 from it (2.44 -> 3.2 nA) raised the top to 14.7 Hz, healthy,
#: with a graded error of 0.34 against its 0.59 (docs/model.md, "The fourth calibration").
START = (("w_cross", 0.8), ("w_12", 2.8278), ("w_a_1", 176.7), ("w_b_2", 70.0363), ("w_ref_1", 15.8327),
         ("w_ref_2", 3.2), ("w_1_a", 26.4559), ("w_1_b", 7.1983), ("w_2_a", 0.0106), ("w_2_b", 0.0109))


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
    spinnaker_ab_hz: tuple[float, float] = (10.5, 13.0)   # the SpiNNaker emulation's CPG_AB alone (section 3.2)
    min_healthy_numerics: float = 0.995   # every Ref rate on float, s16.15 and Loihi's integers
    min_healthy_mismatch: float = 0.95    # every Ref rate under device mismatch


#: The objective's terms and weights. The numbers the paper states and the shape weigh 1 (the steps of
#: the sweep 2); the 5 V steps (read off a figure) 0.5. The roles weigh 1: a set whose P2 -> A, B is
#: vestigial meets the sweep without the paper's mechanism. The hardware: SpiNNaker's CPG_AB alone and the
#: sweep under mismatch weigh 1. The 10 nA caption (qualitative) weighed 0.5 in paper-v3; it now weighs 0:
#: at the paper's cell parameters CPG_AB alone locks at 10 nA wherever A<->B puts SpiNNaker's CPG_AB alone
#: below 13 Hz (docs/model.md, "The 10 nA caption against SpiNNaker"). It is still measured and reported.
WEIGHTS: dict[str, float] = {
    "sweep_low": 1.0, "sweep_high": 1.0, "steps": 2.0, "linearity": 1.0, "ab_2p2na": 1.0,
    "size40_sd": 1.0, "steps_5v": 0.5, "role_1": 1.0, "role_2": 1.0, "ab_10na_faster": 0.0,
    "role_b2": 1.0, "role_12": 1.0, "ab_spinnaker": 1.0, "mismatch_rising": 1.0, "mismatch_healthy": 1.0,
}


#: The failure terms a calibration can score (:attr:`Settings.failure_term`).
FAILURE_TERMS = ("fraction", "margin")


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
    legs: tuple[Leg, ...] = (Leg("graded", 12, sigma=0.04),
                             Leg("eight-hz", 3, eight_hz_weight=2.0, start="best", sigma=0.15))
    popsize: int = 10
    search_seed: int = 11
    #: The first leg's first candidate is the start (paper-v3's search did not score it: False).
    score_start: bool = True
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
    #: The emulations in the fit: the full network at these Ref rates and SpiNNaker's CPG_AB alone, fit seeds.
    emulations: tuple[str, ...] = ("spinnaker-emulated", "loihi-emulated")
    emulation_rates_hz: tuple[float, ...] = (0.0, 180.0)
    fit_spinnaker_ab_band_hz: tuple[float, float] = (10.8, 12.7)
    #: Device mismatch in the fit: the full network at these rates, fit seeds (its own draws per seed).
    mismatch: Mismatch = field(default_factory=Mismatch)
    mismatch_rates_hz: tuple[float, ...] = (0.0, 90.0, 180.0)
    fit_mismatch_step_hz: float = 0.3
    failure_weight: float = 10.0
    #: The failure term: ``"fraction"``, the worst unhealthy fraction (fit criteria) over every condition; or
    #: ``"margin"``, the worst mean shortfall over the numerics (the float sweep, the paper steps, the emulations)
    #: and CPG_AB alone: a run's shortfall is (1 - alternation) / (1 - the acceptance alternation), at most 1, and
    #: 1 for a locked run, so it moves before a run fails (docs/model.md, "A sixth search").
    failure_term: str = "fraction"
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

    def __post_init__(self):
        from scpg.errors import check_choice

        check_choice("failure_term", self.failure_term, FAILURE_TERMS)

    @property
    def trials(self) -> int:
        return sum(leg.generations for leg in self.legs) * self.popsize

    @classmethod
    def quick(cls) -> "Settings":
        """A search of seconds, for tests: every stage runs, nothing is meant to be met."""
        return cls(legs=(Leg("graded", 2), Leg("eight-hz", 1, eight_hz_weight=2.0, start="best")), popsize=4,
                   fit_seeds=(1000, 1001), size40_seeds=(2000, 2001, 2002), duration_ms=1200.0,
                   rates_hz=(0.0, 90.0, 180.0), role_rates_hz=(0.0, 180.0), chunk_candidates=2,
                   emulation_rates_hz=(180.0,), mismatch_rates_hz=(0.0, 180.0),
                   shortlist=2, selection_seeds=(40_000, 40_001), selection_size40_seeds=(41_000, 41_001),
                   ablation_seeds=(60_000,), ablation_rates_hz=(0.0, 180.0), ablation_tries=2,
                   validation_seeds=(50_000, 50_001), validation_rates_hz=(0.0, 90.0, 180.0),
                   validation_duration_ms=1500.0, lockup_voltages=(0.0, 5.0), lockup_duration_ms=1500.0,
                   validation_sizes=(40,))

    @classmethod
    def from_dict(cls, d: dict) -> "Settings":
        """Settings read back from :meth:`to_dict` (:func:`scpg.records.from_json`)."""
        return from_json(cls, d, "settings")

    def to_dict(self) -> dict:
        """The JSON form (:func:`scpg.records.to_json`), as it reads back from a file."""
        return to_json(self)

    def fixed(self) -> dict[str, float]:
        """The free parameters that are not searched."""
        return {"tau_refrac": float(self.tau_refrac), "delay": float(self.delay)}


def start_point(source: str) -> tuple[tuple[str, float], ...]:
    """The weights to start a search from: a preset's (``paper``, ``paper-v3``, ``paper-v2``, ``paper-v1``) or those of a
    calibration record file (its ``parameters``), clipped into :data:`SPACE`."""
    from scpg.errors import ConfigError
    from scpg.model.presets import CALIBRATIONS, calibrated_parameters

    if source in CALIBRATIONS:
        params = calibrated_parameters(source)
    else:
        try:
            params = json.loads(Path(source).read_text())["parameters"]
        except (OSError, ValueError, KeyError, TypeError, RecursionError) as err:   # nested too deep: RecursionError
            raise ConfigError(f"start = {source!r} is neither a preset nor a calibration record "
                              f"({type(err).__name__}); allowed: {', '.join(CALIBRATIONS)} or a JSON file with "
                              "'parameters'") from None
        if not isinstance(params, dict):
            raise ConfigError(f"start = {source!r}: its parameters = {str(params)[:40]!r} is not a table; allowed: "
                              f"a table with every weight of {', '.join(SPACE)}")
    missing = [k for k in SPACE if not isinstance(params.get(k), (int, float))]
    if missing:
        raise ConfigError(f"start = {source!r} has no number for {missing[0]}; allowed: a record with every weight "
                          f"of {', '.join(SPACE)}")
    return tuple((k, float(min(hi, max(lo, params[k])))) for k, (lo, hi) in SPACE.items())


# --------------------------------------------------------------------------- measuring
