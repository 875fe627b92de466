"""The paper's studies as jobs: one batch of seeded runs each, measured into rows.

A :class:`Job` is one chunk for the study runner (:mod:`scpg.studies`): ``seeds``
simulated with one network, one stimulus and one duration (the built-in engine runs it in
one batched call), then measured by a function of :data:`MEASURES` into one row per run.
:func:`run_jobs` hands the jobs to :func:`~scpg.studies.run_chunks` and returns the rows
in job order.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Callable, Sequence

from scpg.model.network import FEEDBACK_PAIR, HALF_CENTRE, Network
from scpg.sensors.schedule import Stimulus
from scpg.studies import StudyContext, rows_of_dicts, run_chunks

#: The layout of a chunk's rows; part of every fingerprint, so that chunks of another layout are never read.
ROWS_FORMAT = "rows-3"


@dataclass(frozen=True)
class Job:
    """One chunk: ``seeds`` simulated with the same network, stimulus and duration.

    ``tags`` are copied into every row (e.g. the population size); ``measure`` names a
    function of :data:`MEASURES` that turns one result into one row.
    """

    key: str
    network: Network
    stimulus: Stimulus
    duration_ms: float
    seeds: tuple[int, ...]
    tags: tuple[tuple[str, object], ...] = ()
    backend: str = "native"
    measure: str = "cpg"
    transient_ms: float = 300.0
    options: tuple[tuple[str, object], ...] = field(default=())

    def fingerprint(self) -> str:
        return repr((ROWS_FORMAT, self.key, self.network, self.stimulus.spec, self.stimulus.times_ms, self.stimulus.values,
                     self.stimulus.unit, self.stimulus.mapping, self.duration_ms, self.seeds, self.tags,
                     self.backend, self.measure, self.transient_ms, self.options))


def measure_cpg(result, job: Job) -> dict:
    """CPG_AB frequency, per-population frequency, alternation and rates of one run (after the transient)."""
    from scpg.analysis.summary import json_safe, population_bursts, startup_ms, summarize

    bursts = population_bursts(result.spikes)
    s = summarize(result, job.transient_ms, bursts=bursts, spectra=False)   # the row reports no spectral measure
    (a, b), (p1, p2) = HALF_CENTRE, FEEDBACK_PAIR
    rhythm = s.rhythm
    row = {"seed": result.seed, "frequency_hz": s.frequency_hz,
           "frequency_a_hz": s.population_frequency_hz.get(a), "frequency_b_hz": s.population_frequency_hz.get(b),
           "alternation": s.alternation,
           "rhythm_healthy": rhythm.healthy if rhythm else None,
           "longest_gap_ms": rhythm.longest_gap_ms if rhythm else None,
           "rate_a_hz": s.rate_hz.get(a), "rate_b_hz": s.rate_hz.get(b),
           "rate_p1_hz": s.rate_hz.get(p1), "rate_p2_hz": s.rate_hz.get(p2),
           "rate_ref_hz": s.rate_hz.get(result.network.sensor_population)}
    if rhythm is not None:
        row["startup_ms"] = startup_ms(bursts[a], bursts[b])
    info = result.info
    for key in ("ring_buffer_saturations", "ring_buffer_shifts"):   # fixed point's provenance, where it has one
        if info is not None and info.get(key) is not None:
            row[key] = info.get(key)
    if s.segments:   # kept whole in the row; tables flatten them into segment{k}_... columns
        row["segments"] = [{"ref_rate_hz": g.ref_rate_hz, "frequency_hz": g.frequency_hz} for g in s.segments]
    return json_safe(row)


MEASURES: dict[str, Callable] = {"cpg": measure_cpg}


def run_job(job: Job) -> list[dict]:
    """Simulate one chunk and measure every run (runs on a Dask worker)."""
    from scpg.backends.isolated import backend_for

    backend = backend_for(job.backend, **dict(job.options))
    results = backend.run(job.network, job.stimulus, job.duration_ms, list(job.seeds))
    tags = dict(job.tags)
    return [{**tags, "backend": job.backend, **MEASURES[job.measure](r, job)} for r in results]


def study_fingerprint(jobs: Sequence[Job]) -> str:
    h = hashlib.sha256()
    for job in jobs:
        h.update(job.fingerprint().encode())
    return h.hexdigest()[:16]


def job_cost(job: Job) -> float:
    """A job's work in cell-milliseconds (networks x cells x simulated ms): what the study runner orders by."""
    return len(job.seeds) * sum(p.size for p in job.network.populations) * job.duration_ms


def run_jobs(name: str, jobs: Sequence[Job], context: StudyContext) -> list[dict]:
    """Run every job that has no chunk file yet; return all rows in job order."""
    chunks = run_chunks(name, study_fingerprint(jobs), [(j.key, run_job, j) for j in jobs], context,
                        valid=rows_of_dicts, cost=job_cost)
    return [row for rows in chunks for row in rows]
