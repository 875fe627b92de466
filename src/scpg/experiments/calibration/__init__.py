"""Calibration of what the paper lost: the weights of its network figure, scored on the *shape* of the response.

The paper's point is that the CPG frequency follows the sensor. A preset whose sweep has
plateaus (the ``paper-v2`` preset: 9.7 Hz from 0 to 40 Hz, 12.4 Hz from 70 to 140 Hz) meets the
two ends and still does not adapt where a robot operates, so the search scores the whole
sweep, 0-180 Hz on a 20 Hz grid, not only its ends.

1. **Search**: CMA-ES (Hansen's ``cma``, seeded) over the ten inter-population weights in log
   space (:data:`SPACE`), from :attr:`Settings.start`; the refractory period and the delay are
   fixed settings (:attr:`Settings.tau_refrac`, :attr:`Settings.delay`). A generation is scored as
   one batched native run per condition kind, each seed's connection pairs drawn once and
   re-weighted (:func:`evaluate_generation`). The objective (:func:`graded_errors`) is the
   weighted RMS, in tolerances, of: the sweep's two ends, every 20 Hz step inside a band, the
   linearity (R²), CPG_AB alone at 2.2 nA, the population-size sd at 40 cells, the 5 V steps,
   four roles of the paper (1 inhibits CPG_AB, 2 excites CPG_AB, B inhibits 2, 1 and 2 inhibit each
   other) each acting by a margin, SpiNNaker's CPG_AB alone in a band, and the sweep under device
   mismatch (rising, healthy); plus ``failure_weight`` times the worst unhealthy fraction of the fit
   seeds on float and on the SpiNNaker and Loihi emulations.
2. **The 8 Hz leg**: the paper's 8 Hz at 0 V (its steps figure) contradicts its 9.5 Hz at the
   same 0 Hz input (its sweep). A second CMA-ES leg starts from the graded leg's best and also
   weighs the 0 V steps' distance from 8 Hz; the Pareto front of all trials on
   (graded error, 8 Hz error) says what 8 Hz costs (:func:`pareto_front`).
3. **Choice** (:func:`choose`): the graded leg's best trials are scored again on separate
   selection seeds (against the winner's curse); in that order, the first whose every role of the
   topology acts as :data:`ROLE_EFFECTS` reads it by ``min_role_effect_hz`` (:func:`ablation`).
4. **Validation** (:func:`validation`) on held-out seeds against the acceptance targets
   (:func:`validation_checks`).

The stages are modules of this package: :mod:`~scpg.experiments.calibration.settings` (space, targets,
settings), :mod:`~scpg.experiments.calibration.objective` (batched runs, measures, the score),
:mod:`~scpg.experiments.calibration.search`, :mod:`~scpg.experiments.calibration.ablation`,
:mod:`~scpg.experiments.calibration.validation`, :mod:`~scpg.experiments.calibration.pipeline`
(:func:`calibrate`, from end to end) and :mod:`~scpg.experiments.calibration.report`; their names are
re-exported here.

Every stage runs as chunks through :func:`scpg.studies.run_chunks` (inline or on
Dask): each finished part of a generation is on disk at once, and a rerun replays the seeded
CMA-ES and reads the finished parts back, so a killed calibration resumes to exactly the record
of an uninterrupted one. ``scpg calibrate`` writes the record (JSON), the front figure and
calibration.md.
"""

from __future__ import annotations

from scpg.experiments.calibration.ablation import (  # noqa: F401
    AblationRow,
    ablation,
    roles_act,
)
from scpg.experiments.calibration.objective import (  # noqa: F401
    BATCH_MEMBERS,
    PAIRS_KEPT,
    PAPER_DIRECTIONS,
    PARTS,
    ROLE_EFFECTS,
    ROLES,
    STEPS_0V,
    STEPS_5V,
    STEPS_MS,
    Condition,
    Score,
    Trial,
    ab_bursts,
    ablated,
    evaluate_generation,
    graded_errors,
    interval_frequency_hz,
    measure,
    network,
    r_squared,
    rates_per_step,
    role_effect,
    role_reading_effect,
    run_batch,
    run_emulated,
    scalar,
    score,
)
from scpg.experiments.calibration.pipeline import (  # noqa: F401
    calibrate,
    choose,
)
from scpg.experiments.calibration.report import (  # noqa: F401
    plot_front,
    save,
    write_markdown,
)
from scpg.experiments.calibration.search import (  # noqa: F401
    decode,
    encode,
    fingerprint,
    pareto_front,
    score_candidates,
    search,
)
from scpg.experiments.calibration.settings import (  # noqa: F401
    SPACE,
    START,
    WEIGHTS,
    Leg,
    Settings,
    Targets,
    start_point,
)
from scpg.experiments.calibration.validation import (  # noqa: F401
    validation,
    validation_checks,
)

__all__ = [
    "AblationRow",
    "BATCH_MEMBERS",
    "Condition",
    "Leg",
    "PAIRS_KEPT",
    "PAPER_DIRECTIONS",
    "PARTS",
    "ROLE_EFFECTS",
    "ROLES",
    "SPACE",
    "START",
    "STEPS_0V",
    "STEPS_5V",
    "STEPS_MS",
    "Score",
    "Settings",
    "Targets",
    "Trial",
    "WEIGHTS",
    "ab_bursts",
    "ablated",
    "ablation",
    "calibrate",
    "choose",
    "decode",
    "encode",
    "evaluate_generation",
    "fingerprint",
    "graded_errors",
    "interval_frequency_hz",
    "measure",
    "network",
    "pareto_front",
    "plot_front",
    "r_squared",
    "rates_per_step",
    "role_effect",
    "role_reading_effect",
    "run_emulated",
    "roles_act",
    "run_batch",
    "save",
    "scalar",
    "score",
    "score_candidates",
    "search",
    "start_point",
    "validation",
    "validation_checks",
    "write_markdown",
]
