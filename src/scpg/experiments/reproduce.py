"""Every experiment of the paper's section 3, one command each (``scpg reproduce NAME``).

Each experiment builds its study as chunks (:mod:`scpg.experiments.jobs` on the runner of :mod:`scpg.studies`),
runs them on Dask, and writes into ``<out>/<name>/``:

``table.csv``    one row per simulation (seed, tags, measured values)
``summary.csv``  the aggregated values the figures and the report use
``*.png``        paper-style figures
``config.json``  the resolved configuration: sizes, seeds, stimulus, backend(s), versions
``report.json``  the report rows: quantity, the paper's value, ours (mean ± sd), within?

``scpg reproduce all`` runs them all and writes ``<out>/report.md`` with the figures.

The paper reports single approximate values ("approximately 5.8 Hz", "minimum
frequencies of 8 Hz and maximum frequencies of 15 Hz") without a spread. We read
each as a band, named per row (``paper_band``), and say whether our mean over seeds falls
in it. The bands are our reading, stated in the report, not numbers from the paper.
"""

from __future__ import annotations

import csv
import platform
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from scpg import __version__
from scpg.errors import ConfigError, check_choice, check_number
from scpg.experiments.jobs import Job, run_jobs
from scpg.flags import comma_items, nested, option
from scpg.model.presets import cpg_ab_network, paper_network
from scpg.outputs import staged
from scpg.plotting import figure, save_figure
from scpg.records import dumps, to_json
from scpg.sensors.schedule import constant, paper_protocol, random_values
from scpg.studies import LOCAL, Scheduling, StudyContext


@dataclass(frozen=True)
class Size:
    """How big a run is: ``quick`` (tests, seconds) or ``full`` (the paper's scale)."""

    quick: bool

    def pick(self, quick, full):
        return quick if self.quick else full


@dataclass(frozen=True)
class Context:
    """One experiment's run: where and how its chunks run (``study``), its size, backends and first seed;
    ``results``: where its figures and tables go until they replace the earlier ones (a staging folder)."""

    study: StudyContext
    size: Size
    backends: tuple[str, ...]
    seed_base: int = 1
    results: Path | None = None

    @property
    def out(self) -> Path:
        return self.results or self.study.out

    def seeds(self, n: int) -> tuple[int, ...]:
        """``n`` consecutive run seeds from ``--seed`` (default 1)."""
        return tuple(range(self.seed_base, self.seed_base + n))


@dataclass(frozen=True)
class ReportRow:
    """One number of the paper beside ours: mean ± sd over ``n`` values, whether it is within our band.

    ``paper`` is the paper's value (a number or its words), ``paper_band`` our reading of it as an
    interval (None where a check function decides), ``healthy_fraction`` the share of the runs
    behind the number with a healthy rhythm (None where no runs are behind it).
    """

    experiment: str
    quantity: str
    unit: str
    paper: Any
    paper_band: tuple[float, float] | None
    ours_mean: float
    ours_sd: float
    n: int
    within: bool | None
    note: str = ""
    healthy_fraction: float | None = None

    @property
    def distance(self) -> float | None:
        """Ours minus the paper's value, where the paper gives a number (None where it gives words)."""
        paper = self.paper
        if isinstance(paper, bool) or not isinstance(paper, (int, float)) or not np.isfinite(self.ours_mean):
            return None
        return float(self.ours_mean - paper)

    @property
    def verdict(self) -> str:
        """``ok`` / ``MISS`` against a band; ``holds`` / ``FAILS`` for a claim in words checked by a rule;
        ``no band`` for a number of the paper that no band reads (never ``ok``: see :attr:`distance`)."""
        if self.paper_band is not None:
            return "ok" if self.within else "MISS"
        if self.distance is not None or self.within is None:
            return "no band"
        return "holds" if self.within else "FAILS"

    def to_json(self) -> dict:
        return {**to_json(self), "verdict": self.verdict, "distance": self.distance}


@dataclass(frozen=True)
class ExperimentResult:
    """What one experiment produced: table rows (one per simulation), report rows, jobs, figures, summary rows."""

    rows: list[dict]
    report: list[ReportRow]
    jobs: list[Job]
    figures: list[str]
    summary: list[dict] | None = None
    extras: dict = field(default_factory=dict)


def _row(experiment, quantity, paper, band, values, note="", unit="Hz", check=None, runs=None) -> ReportRow:
    """One report row: our mean ± sd over ``values`` against the paper's value and our band for it.

    ``runs``: the table rows (one per simulation) behind the number; the row then says which
    fraction of them had a healthy rhythm (``rhythm_healthy``).
    """
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    mean = float(v.mean()) if len(v) else float("nan")
    sd = float(v.std(ddof=1)) if len(v) > 1 else 0.0
    if check is not None:
        within = bool(check(mean))
    elif band is not None:
        within = bool(band[0] <= mean <= band[1])
    else:
        within = None
    healthy = None
    if runs:
        flags = [r.get("rhythm_healthy") for r in runs if r.get("rhythm_healthy") is not None]
        healthy = float(np.mean([bool(f) for f in flags])) if flags else None
    return ReportRow(experiment, quantity, unit, paper, None if band is None else (float(band[0]), float(band[1])),
                     mean, sd, int(len(v)), within, note, healthy)


def _band(value: float, rel: float = 0.1) -> tuple[float, float]:
    """An "approximately ``value``" read as ``value`` ± ``rel``."""
    return (value * (1 - rel), value * (1 + rel))


def flat_row(row: dict) -> dict:
    """A row for a table: its ``segments`` list spread into ``segment{k}_ref_hz`` and ``segment{k}_frequency_hz``."""
    if "segments" not in row:
        return row
    out = {k: v for k, v in row.items() if k != "segments"}
    for k, seg in enumerate(row["segments"]):
        out[f"segment{k}_ref_hz"] = seg["ref_rate_hz"]
        out[f"segment{k}_frequency_hz"] = seg["frequency_hz"]
    return out


def _write_table(rows: list[dict], path: Path) -> None:
    rows = [flat_row(r) for r in rows]
    fields = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    try:  # Parquet beside the CSV where pyarrow is installed (the [distributed] extra)
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.Table.from_pylist(rows), path.with_suffix(".parquet"))
    except ImportError:
        pass


def _raster(job: Job, path: Path, title: str) -> None:
    """The paper-style figure of one run: raster of the five populations, Ref rate, CPG frequency."""
    from scpg.backends.registry import get_backend
    from scpg.plotting import plot_run

    result = get_backend("native").run(job.network, job.stimulus, job.duration_ms, [job.seeds[0]])[0]
    plot_run(result, path, title=title)


# --------------------------------------------------------------------------- experiments

def cpg_ab(ctx: Context) -> ExperimentResult:
    """Section 3.1.1: CPG_AB alone at I_st = 2.2 nA and 10 nA."""
    seeds = ctx.seeds(ctx.size.pick(4, 20))
    duration = ctx.size.pick(2000.0, 5000.0)
    jobs = [Job(f"cpg-ab/i_st={i}", cpg_ab_network(i_st=i), constant(0.0), duration, seeds, (("i_st_na", i),))
            for i in (2.2, 10.0)]
    rows = run_jobs("cpg-ab", jobs, ctx.study)
    lo = [r for r in rows if r["i_st_na"] == 2.2]
    hi = [r for r in rows if r["i_st_na"] == 10.0]
    for job, label in zip(jobs, ("2.2", "10")):
        _raster(job, ctx.out / f"raster_{label.replace('.', 'p')}nA.png", f"CPG_AB with {label} nA")
    f_lo = np.mean([r["frequency_hz"] or 0 for r in lo])
    report = [
        _row("cpg-ab", "frequency per population, 2.2 nA", 5.8, _band(5.8),
             [x for r in lo for x in (r["frequency_a_hz"], r["frequency_b_hz"])], runs=lo),
        _row("cpg-ab", "CPG_AB frequency (A+B), 2.2 nA", 11.6, _band(11.6), [r["frequency_hz"] for r in lo], runs=lo),
        _row("cpg-ab", "alternation index, 2.2 nA", "alternating", None, [r["alternation"] for r in lo],
             unit="", check=lambda m: m > 0.85, note="paper: A and B alternate; ours must exceed 0.85", runs=lo),
        _row("cpg-ab", "CPG_AB frequency (A+B), 10 nA", "higher than at 2.2 nA", None,
             [r["frequency_hz"] for r in hi], check=lambda m: m > f_lo,
             note="paper: faster and noisier; ours: one half-centre wins and the other falls silent, the price of "
                  "SpiNNaker's CPG_AB alone under 13 Hz (docs/model.md, the 10 nA caption)", runs=hi),
        _row("cpg-ab", "firing rate of A, 10 nA", "higher, noisier", None, [r["rate_a_hz"] for r in hi],
             check=lambda m: m > 3 * np.mean([r["rate_a_hz"] for r in lo]), note="more than 3x the 2.2 nA rate",
             runs=hi),
    ]
    return ExperimentResult(rows, report, jobs, ["raster_2p2nA.png", "raster_10nA.png"])


def population_size_jobs(ctx: Context) -> tuple[tuple[int, ...], int, list[Job]]:
    """The population-size study's ``(sizes, simulations per size, jobs)``: chunks of seeded CPG_AB runs."""
    sizes = ctx.size.pick((10, 40, 100), tuple(range(10, 101, 10)))
    n_sims = ctx.size.pick(24, 1000)
    chunk = ctx.size.pick(12, 100)
    duration = ctx.size.pick(2000.0, 5000.0)
    jobs = []
    for i, n in enumerate(sizes):
        net = cpg_ab_network(n=n)
        for c in range(0, n_sims, chunk):
            first = 100_000 * (i + 1) + ctx.seed_base - 1
            seeds = tuple(range(first + c, first + min(c + chunk, n_sims)))
            jobs.append(Job(f"population-size/n={n}/chunk={c // chunk:04d}", net, constant(0.0), duration, seeds,
                            (("size", n),)))
    return sizes, n_sims, jobs


def population_size(ctx: Context) -> ExperimentResult:
    """Section 3.1: CPG_AB frequency statistics per population size (1000 simulations per size)."""
    sizes, n_sims, jobs = population_size_jobs(ctx)
    rows = run_jobs("population-size", jobs, ctx.study)
    summary = []
    for n in sizes:
        f = np.array([r["frequency_hz"] or 0.0 for r in rows if r["size"] == n])
        summary.append({"size": n, "n": len(f), "mean_hz": f.mean(), "min_hz": f.min(), "max_hz": f.max(),
                        "sd_hz": f.std(ddof=1),
                        "healthy_fraction": float(np.mean([bool(r.get("rhythm_healthy")) for r in rows
                                                           if r["size"] == n]))})
    fig, (ax, ax2) = figure(2, 1, figsize=(6.5, 6), sharex=True)
    x = [s["size"] for s in summary]
    ax.plot(x, [s["mean_hz"] for s in summary], "o-", label="mean")
    ax.fill_between(x, [s["min_hz"] for s in summary], [s["max_hz"] for s in summary], alpha=0.3, label="min-max")
    ax.set_ylabel("CPG_AB frequency (Hz)")
    ax.set_title(f"CPG_AB frequency per population size ({n_sims} simulations each)")
    ax.legend()
    ax2.plot(x, [s["sd_hz"] for s in summary], "o-", color="tab:red")
    ax2.axhline(1.5, color="k", ls=":", lw=1, label="1.5 Hz (the paper's bound)")
    ax2.set_ylabel("sd (Hz)")
    ax2.set_xlabel("neurons per population")
    ax2.legend()
    save_figure(fig, ctx.out / "population_size.png")
    big = [s for s in summary if s["size"] >= 40]
    sd_min = min(summary, key=lambda s: s["sd_hz"])
    report = [
        _row("population-size", "largest sd for sizes >= 40", "< 1.5", (0.0, 1.5), [max(s["sd_hz"] for s in big)],
             runs=[r for r in rows if r["size"] >= 40]),
        _row("population-size", "size with the smallest sd", 100, None, [sd_min["size"]], unit="neurons",
             check=lambda m: m == max(sizes), note="paper: 100 neurons the most stable",
             runs=[r for r in rows if r["size"] == sd_min["size"]]),
    ]
    return ExperimentResult(rows, report, jobs, ["population_size.png"], summary)


def _protocol(ctx: Context, name: str, stimuli: list[tuple[str, object]], duration: float) -> tuple[list, list]:
    seeds = ctx.seeds(ctx.size.pick(3, 10))
    jobs = [Job(f"{name}/{label}", paper_network(), stim, duration, seeds, (("stimulus", label),), transient_ms=0.0)
            for label, stim in stimuli]
    return jobs, run_jobs(name, jobs, ctx.study)


def _segment_table(rows: list[dict], label: str) -> list[dict]:
    mine = [r for r in rows if r["stimulus"] == label]
    out = []
    for k, seg in enumerate(mine[0]["segments"]):
        f = np.array([r["segments"][k]["frequency_hz"] or 0.0 for r in mine])
        out.append({"stimulus": label, "segment": k, "ref_rate_hz": seg["ref_rate_hz"],
                    "mean_hz": f.mean(), "sd_hz": f.std(ddof=1) if len(f) > 1 else 0.0, "n": len(f)})
    return out


def _plot_segments(summary: list[dict], path: Path, title: str) -> None:
    fig, ax = figure(figsize=(6.5, 3.8))
    for label in dict.fromkeys(s["stimulus"] for s in summary):
        mine = [s for s in summary if s["stimulus"] == label]
        ax.errorbar([s["ref_rate_hz"] for s in mine], [s["mean_hz"] for s in mine],
                    yerr=[s["sd_hz"] for s in mine], fmt="o", capsize=2, label=label)
    ax.set_xlabel("Ref rate in the segment (Hz)")
    ax.set_ylabel("CPG_AB frequency (Hz)")
    ax.set_title(title)
    ax.legend(fontsize=8)
    save_figure(fig, path)


def steps(ctx: Context) -> ExperimentResult:
    """Section 3.1.2: 5 V during 1-2 s and 3-4 s, 0 V otherwise."""
    jobs, rows = _protocol(ctx, "steps", [("paper-steps", paper_protocol("paper-steps"))], 5000.0)
    summary = _segment_table(rows, "paper-steps")
    _raster(jobs[0], ctx.out / "raster_steps.png", "sCPG under the 0 V / 5 V protocol")
    _plot_segments(summary, ctx.out / "segments_steps.png", "CPG_AB frequency per segment, 0 V / 5 V")
    low = [r["segments"][k]["frequency_hz"] for r in rows for k in (0, 2, 4)]
    high = [r["segments"][k]["frequency_hz"] for r in rows for k in (1, 3)]
    report = [_row("steps", "frequency at 0 V (minimum)", 8.0, (7.0, 9.0), low, note="band: 8 ± 1 Hz", runs=rows),
              _row("steps", "frequency at 5 V (maximum)", 15.0, (14.0, 16.0), high, note="band: 15 ± 1 Hz",
                   runs=rows)]
    return ExperimentResult(rows, report, jobs, ["raster_steps.png", "segments_steps.png"], summary)


def random(ctx: Context) -> ExperimentResult:
    """Section 3.1.2: ten Ref rates of 500 ms each (the paper's list, and seeded random values)."""
    stimuli = [("paper-random", paper_protocol("paper-random")),
               ("seeded-random", random_values(10, 500.0, 0.0, 171.0, seed=2024))]
    jobs, rows = _protocol(ctx, "random", stimuli, 5000.0)
    summary = _segment_table(rows, "paper-random") + _segment_table(rows, "seeded-random")
    _raster(jobs[0], ctx.out / "raster_random.png", "sCPG under ten Ref rates (the paper's list)")
    _raster(jobs[1], ctx.out / "raster_seeded_random.png", "sCPG under ten seeded random Ref rates")
    _plot_segments(summary, ctx.out / "segments_random.png", "CPG_AB frequency per 500 ms segment")
    # Every segment counts, the first (171 Hz, the protocol's only one above 150 Hz) too: each run's
    # start-up transient (random initial V; A and B not yet alternating) is measured and left out of it.
    paper_segments = [s for s in summary if s["stimulus"] == "paper-random"]
    f_seg = {s["ref_rate_hz"]: s["mean_hz"] for s in paper_segments}
    r = float(np.corrcoef(list(f_seg), list(f_seg.values()))[0, 1])
    startup = [x["startup_ms"] for x in rows if x["stimulus"] == "paper-random" and x.get("startup_ms") is not None]
    su = f"start-up {np.median(startup):.0f} ms (median; max {np.max(startup):.0f})" if startup else "no start-up"
    report = [
        _row("random", "maximum segment frequency", 15.0, (14.0, 16.0), [max(f_seg.values())],
             note=f"band: 15 ± 1 Hz; every segment, the first after the {su}", runs=rows),
        _row("random", "minimum segment frequency", 8.0, (7.0, 9.0), [min(f_seg.values())], note="band: 8 ± 1 Hz",
             runs=rows),
        _row("random", "correlation of segment frequency with Ref rate", "adapts", None, [r], unit="",
             check=lambda m: m > 0.5, note="paper: the CPG adapts to each value; ours: Pearson r > 0.5 "
                                            "over all ten segments", runs=rows),
    ]
    figures = ["raster_random.png", "raster_seeded_random.png", "segments_random.png"]
    return ExperimentResult(rows, report, jobs, figures, summary)


def ramp(ctx: Context) -> ExperimentResult:
    """Section 3.1.2: +20 Hz every 500 ms, the last value 17 % past 171 Hz."""
    jobs, rows = _protocol(ctx, "ramp", [("paper-ramp", paper_protocol("paper-ramp"))], 5500.0)
    summary = _segment_table(rows, "paper-ramp")
    _raster(jobs[0], ctx.out / "raster_ramp.png", "sCPG under a Ref ramp (+20 Hz / 500 ms)")
    _plot_segments(summary, ctx.out / "segments_ramp.png", "CPG_AB frequency along the ramp")
    f = [s["mean_hz"] for s in summary]
    top = [s["mean_hz"] for s in summary if s["ref_rate_hz"] >= 160]
    report = [
        _row("ramp", "maximum segment frequency", 15.0, (14.0, 16.0), [max(f)], note="band: 15 ± 1 Hz", runs=rows),
        _row("ramp", "rise from 160 Hz to the last value", "does not increase", None, [top[-1] - top[0]],
             check=lambda m: m < 1.0, note="saturation: less than 1 Hz more past 160 Hz", runs=rows),
    ]
    return ExperimentResult(rows, report, jobs, ["raster_ramp.png", "segments_ramp.png"], summary)


def sweep(ctx: Context) -> ExperimentResult:
    """Section 3.3 and the comparison figure: Ref 0 -> 180 Hz, several seeds, one curve per backend."""
    from scpg.experiments.compare import plot_sweep, sweep_statistics

    rates = ctx.size.pick((0.0, 90.0, 180.0), tuple(float(r) for r in range(0, 181, 20)))
    seeds = ctx.seeds(ctx.size.pick(3, 10))
    duration = ctx.size.pick(2000.0, 3000.0)
    jobs = [Job(f"sweep/{b}/ref={r:g}", paper_network(), constant(r, "Hz"), duration, seeds,
                (("ref_rate_hz", r),), backend=b) for b in ctx.backends for r in rates]
    rows = run_jobs("sweep", jobs, ctx.study)
    stats = sweep_statistics(rows)
    plot_sweep(stats, ctx.out / "sweep.png")
    curve = stats["curves"][ctx.backends[0]]
    ref = [r for r in rows if r["backend"] == ctx.backends[0]]
    first = [r for r in ref if r["ref_rate_hz"] == rates[0]]
    last = [r for r in ref if r["ref_rate_hz"] == rates[-1]]
    report = [
        _row("sweep", f"frequency at Ref {rates[0]:g} Hz ({ctx.backends[0]})", 9.5, (8.5, 10.5),
             [r["frequency_hz"] for r in first], note="band: 9.5 ± 1 Hz (Brian 2 in the paper)", runs=first),
        _row("sweep", f"frequency at Ref {rates[-1]:g} Hz ({ctx.backends[0]})", 14.9, (13.9, 15.9),
             [r["frequency_hz"] for r in last], note="band: 14.9 ± 1 Hz", runs=last),
        _row("sweep", "frequency rises with Ref (mean curve, last - first)", "rises", None,
             [curve["mean_hz"][-1] - curve["mean_hz"][0]], check=lambda m: m > 0, runs=ref),
    ]
    for name, r in stats["pearson_r"].items():
        report.append(_row("sweep", f"Pearson r, {name} vs {stats['reference']}", 0.905, None, [r], unit="",
                           check=lambda m: m >= 0.905, note="paper: 0.905 (Brian 2 vs SpiNNaker); ours >= 0.905"))
    summary = [{"backend": b, "ref_rate_hz": rate, "mean_hz": c["mean_hz"][k], "sd_hz": c["sd_hz"][k]}
               for b, c in stats["curves"].items() for k, rate in enumerate(stats["rates_hz"])]
    return ExperimentResult(rows, report, jobs, ["sweep.png"], summary, {"pearson_r": stats["pearson_r"]})


def spinnaker(ctx: Context) -> ExperimentResult:
    """Section 3.2 on the fixed-point emulation: CPG_AB alone, the Ref sweep, the 0.1 / 171 Hz extremes."""
    from scpg.experiments.compare import plot_sweep, sweep_statistics

    seeds = ctx.seeds(ctx.size.pick(3, 10))
    duration = ctx.size.pick(2000.0, 3000.0)
    rates = ctx.size.pick((0.0, 90.0, 180.0), tuple(float(r) for r in range(0, 181, 20)))
    emu = "spinnaker-emulated"
    jobs = [Job("spinnaker/cpg-ab", cpg_ab_network(), constant(0.0), duration, seeds, (("case", "cpg-ab"),),
                backend=emu)]
    jobs += [Job(f"spinnaker/{b}/ref={r:g}", paper_network(), constant(r, "Hz"), duration, seeds,
                 (("case", "sweep"), ("ref_rate_hz", r)), backend=b) for b in ("native", emu) for r in rates]
    jobs += [Job(f"spinnaker/{emu}/extreme={r:g}", paper_network(), constant(r, "Hz"), duration, seeds,
                 (("case", "extreme"), ("ref_rate_hz", r)), backend=emu) for r in (0.1, 171.0)]
    # sPyNNaker's ring-buffer statistic swept (docs/spinnaker.md): does saturation or scaling explain the paper's column?
    settings = ctx.size.pick(RING_BUFFER_SETTINGS[:2], RING_BUFFER_SETTINGS)
    jobs += [Job(f"spinnaker/{emu}/sps={sps:g},sigma={sigma:g}/ref={r:g}", paper_network(), constant(r, "Hz"),
                 duration, seeds, (("case", "ring-buffer"), ("spikes_per_second", sps), ("ring_buffer_sigma", sigma),
                                   ("ref_rate_hz", r)), backend=emu,
                 options=(("spikes_per_second", sps), ("ring_buffer_sigma", sigma)))
             for sps, sigma in settings for r in (rates[0], rates[-1])]
    rows = run_jobs("spinnaker", jobs, ctx.study)
    ring = ring_buffer_table(rows, rates[0], rates[-1])
    stats = sweep_statistics([r for r in rows if r["case"] == "sweep"])
    plot_sweep(stats, ctx.out / "sweep_spinnaker.png", "Ref sweep: exact engine vs SpiNNaker fixed point")
    emu_curve = stats["curves"][emu]["mean_hz"]
    ext = {r: [x["frequency_hz"] for x in rows if x["case"] == "extreme" and x["ref_rate_hz"] == r]
           for r in (0.1, 171.0)}
    report = [
        _row("spinnaker", "CPG_AB alone, A+B (fixed point)", 11.62, _band(11.62),
             [r["frequency_hz"] for r in rows if r["case"] == "cpg-ab"]),
        _row("spinnaker", f"sweep: frequency at Ref {rates[0]:g} Hz (fixed point)", 11.62, _band(11.62),
             [r["frequency_hz"] for r in rows if r["case"] == "sweep" and r["backend"] == emu
              and r["ref_rate_hz"] == rates[0]]),
        _row("spinnaker", f"sweep: frequency at Ref {rates[-1]:g} Hz (fixed point)", 26.66, _band(26.66),
             [r["frequency_hz"] for r in rows if r["case"] == "sweep" and r["backend"] == emu
              and r["ref_rate_hz"] == rates[-1]]),
        _row("spinnaker", "Pearson r, fixed point vs exact (= Brian 2)", 0.905, (0.8, 1.0),
             [stats["pearson_r"][emu]], unit="", note="native and Brian 2 give identical spikes"),
        _row("spinnaker", "Ref 0.1 Hz (fixed point)", 12.5, _band(12.5), ext[0.1]),
        _row("spinnaker", "Ref 171 Hz (fixed point), the paper's peak", 27.5, _band(27.5), ext[171.0]),
        _row("spinnaker", "range of the mean sweep curve (fixed point)", round(26.66 - 11.62, 2), None,
             [max(emu_curve) - min(emu_curve)], check=lambda m: m > 0,
             note="paper: 15 Hz of range on SpiNNaker, 5.4 Hz in Brian 2"),
    ]
    closest = min(ring, key=lambda x: x["distance_hz"])
    report.append(_row("spinnaker", "ring-buffer setting closest to the paper's 11.62 / 26.66 Hz (distance, Hz)",
                       0.0, None, [closest["distance_hz"]], check=lambda m: m >= 0.0,
                       note=f"spikes_per_second {closest['spikes_per_second']:g}, sigma "
                            f"{closest['ring_buffer_sigma']:g}: {closest['low_hz']:.2f} / {closest['high_hz']:.2f} Hz"))
    summary = [{"backend": b, "ref_rate_hz": rate, "mean_hz": c["mean_hz"][k], "sd_hz": c["sd_hz"][k]}
               for b, c in stats["curves"].items() for k, rate in enumerate(stats["rates_hz"])]
    return ExperimentResult(rows, report, jobs, ["sweep_spinnaker.png"], summary, {"ring_buffer_settings": ring})


#: sPyNNaker's ring-buffer statistic (spikes_per_second in Hz, ring_buffer_sigma) swept by ``reproduce
#: spinnaker``: sPyNNaker's default (30, 5) and the project's (200, 5) first, then coarser and finer scalings.
RING_BUFFER_SETTINGS = ((30.0, 5.0), (200.0, 5.0), (10.0, 5.0), (30.0, 1.0), (100.0, 5.0), (1000.0, 5.0))
#: The paper's SpiNNaker column at Ref 0 and 180 Hz (section 3.2).
PAPER_SPINNAKER_HZ = (11.62, 26.66)


def ring_buffer_table(rows: list[dict], low_rate: float, high_rate: float) -> list[dict]:
    """Per ring-buffer setting: the mean frequency at the sweep's two ends, healthy fraction, saturations
    per network-second, and the distance (RMS, Hz) to the paper's SpiNNaker column."""
    out = []
    keys = sorted({(r["spikes_per_second"], r["ring_buffer_sigma"]) for r in rows if r["case"] == "ring-buffer"})
    for sps, sigma in keys:
        mine = [r for r in rows if r["case"] == "ring-buffer" and r["spikes_per_second"] == sps
                and r["ring_buffer_sigma"] == sigma]
        ends = {}
        for rate in (low_rate, high_rate):
            at = [r for r in mine if r["ref_rate_hz"] == rate]
            ends[rate] = (float(np.mean([r["frequency_hz"] for r in at])),
                          float(np.mean([bool(r["rhythm_healthy"]) for r in at])))
        (lo, h_lo), (hi, h_hi) = ends[low_rate], ends[high_rate]
        out.append({"spikes_per_second": sps, "ring_buffer_sigma": sigma, "low_hz": lo, "high_hz": hi,
                    "healthy_low": h_lo, "healthy_high": h_hi,
                    "saturations_per_run": float(np.mean([r.get("ring_buffer_saturations", 0) for r in mine])),
                    "shifts": mine[0].get("ring_buffer_shifts"),
                    "distance_hz": float(np.sqrt(((lo - PAPER_SPINNAKER_HZ[0]) ** 2
                                                  + (hi - PAPER_SPINNAKER_HZ[1]) ** 2) / 2))})
    return out


#: The three numerics side by side in ``scpg reproduce loihi``: exact float, SpiNNaker and Loihi 2 fixed point.
PLATFORMS = ("native", "spinnaker-emulated", "loihi-emulated")


def loihi(ctx: Context) -> ExperimentResult:
    """The same sCPG on the two neuromorphic platforms' numerics: CPG_AB alone and the Ref sweep.

    Exact float (the built-in engine, = Brian 2 and NEST), SpiNNaker's s16.15 fixed point and
    Loihi 2's integer LIF, on the same seeds and draws; one figure, one table.
    """
    from scpg.experiments.compare import sweep_statistics

    seeds = ctx.seeds(ctx.size.pick(3, 10))
    duration = ctx.size.pick(2000.0, 3000.0)
    rates = ctx.size.pick((0.0, 90.0, 180.0), tuple(float(r) for r in range(0, 181, 20)))
    jobs = [Job(f"loihi/{b}/cpg-ab", cpg_ab_network(), constant(0.0), duration, seeds, (("case", "cpg-ab"),),
                backend=b) for b in PLATFORMS]
    jobs += [Job(f"loihi/{b}/ref={r:g}", paper_network(), constant(r, "Hz"), duration, seeds,
                 (("case", "sweep"), ("ref_rate_hz", r)), backend=b) for b in PLATFORMS for r in rates]
    rows = run_jobs("loihi", jobs, ctx.study)
    stats = sweep_statistics([r for r in rows if r["case"] == "sweep"])
    alone = {b: [r["frequency_hz"] or 0.0 for r in rows if r["case"] == "cpg-ab" and r["backend"] == b]
             for b in PLATFORMS}
    _plot_platforms(stats, alone, ctx.out / "platforms.png")
    report = []
    for b in PLATFORMS:
        mine = [r for r in rows if r["backend"] == b]
        report.append(_row("loihi", f"CPG_AB alone, A+B ({b})", 11.6, _band(11.6), alone[b],
                           runs=[r for r in mine if r["case"] == "cpg-ab"]))
        for rate, paper, band in ((rates[0], 9.5, (8.5, 10.5)), (rates[-1], 14.9, (13.9, 15.9))):
            sel = [r for r in mine if r["case"] == "sweep" and r["ref_rate_hz"] == rate]
            report.append(_row("loihi", f"sweep: frequency at Ref {rate:g} Hz ({b})", paper, band,
                               [r["frequency_hz"] for r in sel], note="paper: Brian 2's value", runs=sel))
    for name, r in stats["pearson_r"].items():
        report.append(_row("loihi", f"Pearson r of the sweep, {name} vs {stats['reference']}", 0.905, (0.8, 1.0),
                           [r], unit="", note="paper: 0.905 (Brian 2 vs SpiNNaker)"))
    summary = [{"backend": b, "case": "sweep", "ref_rate_hz": rate, "mean_hz": c["mean_hz"][k], "sd_hz": c["sd_hz"][k]}
               for b, c in stats["curves"].items() for k, rate in enumerate(stats["rates_hz"])]
    summary += [{"backend": b, "case": "cpg-ab", "ref_rate_hz": 0.0, "mean_hz": float(np.mean(alone[b])),
                 "sd_hz": float(np.std(alone[b], ddof=1)) if len(alone[b]) > 1 else 0.0} for b in PLATFORMS]
    return ExperimentResult(rows, report, jobs, ["platforms.png"], summary)


def _plot_platforms(stats: dict, alone: dict, path: Path) -> None:
    """CPG_AB alone per platform (left) and the Ref sweep per platform (right)."""
    fig, (ax, ax2) = figure(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [1, 2.4]})
    names = list(alone)
    means = [float(np.mean(alone[b])) for b in names]
    sds = [float(np.std(alone[b], ddof=1)) if len(alone[b]) > 1 else 0.0 for b in names]
    ax.bar(range(len(names)), means, yerr=sds, capsize=3, color=["tab:blue", "tab:orange", "tab:green"])
    ax.axhline(11.6, color="k", ls=":", lw=1, label="paper 11.6 Hz")
    ax.set_xticks(range(len(names)), [n.replace("-emulated", "\n(emulated)") for n in names], fontsize=8)
    ax.set_ylabel("CPG_AB frequency (Hz)")
    ax.set_title("CPG_AB alone (2.2 nA)")
    ax.legend(fontsize=8)
    rates = np.array(stats["rates_hz"])
    for k, (name, c) in enumerate(stats["curves"].items()):
        m, sd = np.array(c["mean_hz"]), np.array(c["sd_hz"])
        r = stats["pearson_r"].get(name)
        label = name if r is None else f"{name} (r = {r:.3f})"
        ax2.errorbar(rates + (k - 1) * 1.2, m, yerr=[np.minimum(sd, m), sd], marker="osD"[k % 3], ms=4, capsize=2,
                     label=label, mfc="none" if k else None)
    ax2.set_ylim(bottom=0)
    ax2.set_xlabel("Ref rate (Hz)")
    ax2.set_ylabel("CPG_AB frequency (Hz)")
    ax2.set_title("The full sCPG over the Ref sweep: exact float, SpiNNaker and Loihi 2 numerics")
    ax2.legend(fontsize=8)
    save_figure(fig, path)


EXPERIMENTS: dict[str, Callable[[Context], ExperimentResult]] = {
    "cpg-ab": cpg_ab, "population-size": population_size, "steps": steps, "random": random, "ramp": ramp,
    "sweep": sweep, "compare": sweep, "spinnaker": spinnaker, "loihi": loihi,
}


def _versions(backends) -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out = {"scpg": __version__, "python": platform.python_version(), "numpy": np.__version__}
    for pkg in ("numba", "dask", "distributed", "brian2", "pyNN", "nest-simulator"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            pass
    return out


#: Files an experiment's result may hold besides its figures (an earlier result's that a rerun does not write go).
RESULT_FILES = ("table.csv", "table.parquet", "summary.csv", "summary.parquet", "extras.json", "config.json",
                "report.json")


def _export_runs(jobs, folder: Path, formats: tuple[str, ...]) -> None:
    """Each job's first run, simulated again on its backend, in the field's formats."""
    import re

    from scpg.backends.isolated import backend_for
    from scpg.experiments.config import RunConfig
    from scpg.experiments.formats import record_of, write_format

    for job in jobs:
        seed = job.seeds[0]
        result = backend_for(job.backend, **dict(job.options)).run(job.network, job.stimulus, job.duration_ms,
                                                                   [seed])[0]
        cfg = RunConfig(job.network, job.stimulus, job.duration_ms, seed, job.backend)
        stem = "run_" + re.sub(r"[^A-Za-z0-9_.=-]+", "_", job.key) + f"_seed{seed}"
        for name in formats:
            write_format(record_of(cfg, result), folder, name, stem)


@dataclass(frozen=True)
class ReproduceOptions:
    """What ``scpg reproduce`` was asked (its arguments and flags, one per field): the experiment (or ``all``),
    test size, the backends of the sweep and compare experiments, the spike formats of each job's first run,
    how the chunks run and the first run seed."""

    name: str = field(default="all", metadata=option(lambda: f"experiment: {', '.join(EXPERIMENTS)}, or all",
                                                     positional=True))
    quick: bool = field(default=False, metadata=option("test-size run (seconds instead of minutes)"))
    scheduling: Scheduling = field(default=Scheduling(), metadata=nested(Scheduling))
    backends: str | None = field(default=None, metadata=option(
        "sweep/compare: comma-separated backends (first = reference)"))
    format: str | None = field(default=None, metadata=option(
        "also each job's first run as nwb and/or neo (comma-separated; run_<job>_seed<k>.nwb beside the tables; "
        "docs/formats.md)"))
    seed: int = field(default=1, metadata=option(
        "first run seed: every experiment uses consecutive seeds from it (default 1)"))

    def __post_init__(self) -> None:
        check_number("seed", self.seed, low=0, high=2**31 - 1_000_000, integer=True)
        self.backend_names, self.formats      # each list checked here: no empty item, none twice

    @property
    def backend_names(self) -> tuple[str, ...] | None:
        return comma_items("backends", self.backends)

    @property
    def formats(self) -> tuple[str, ...]:
        return comma_items("format", self.format) or ()


def reproduce(name: str, out: str | Path, quick: bool = False, scheduler: str = LOCAL, workers: int | None = None,
              backends: tuple[str, ...] | None = None, progress: bool = True, seed_base: int = 1,
              formats: tuple[str, ...] = ()) -> dict:
    """Run experiment ``name`` (or ``all``) into ``out``; returns the report rows per experiment.

    ``formats`` (``nwb``, ``neo``): also each job's first run, simulated again, as ``run_<job>_seed<k>.nwb``
    (or ``.nix``) beside the tables (:mod:`scpg.experiments.formats`).

    ``seed_base``: the first run seed of every experiment (``--seed``); each uses consecutive seeds from it.
    """
    study = StudyContext(Path(out), scheduler, workers, progress)   # a bad scheduler fails here
    from scpg.experiments.formats import SPIKE_FORMATS

    for f in formats:
        check_choice("format", f, list(SPIKE_FORMATS))
    names = list(dict.fromkeys(n for n in EXPERIMENTS if n != "compare")) if name == "all" else [name]
    for n in names:
        if n not in EXPERIMENTS:
            raise ConfigError(f"experiment = {n!r} is unknown; allowed: {', '.join(EXPERIMENTS)}, all")
    if backends is None:
        backends = ("native", "brian2") if name == "compare" else ("native",)
    from scpg.backends.registry import check_installed

    for b in backends:
        check_installed(b)  # a missing extra fails before any work (no simulator imported here)
    out = Path(out)
    with ExitStack() as cluster:
        if len(names) > 1:   # one warm cluster for every study of ``all`` (a single study starts one only if it must)
            study = cluster.enter_context(study.connected())
        done = _reproduce(names, name, study, quick, backends, seed_base, scheduler, formats)
    if name == "all":
        with staged(out) as tmp:
            write_report(done, tmp / "report.md", quick, seed_base)
    return done


def _reproduce(names, name, study, quick, backends, seed_base, scheduler, formats) -> dict:
    done = {}
    for n in names:
        study_n = study.under(n) if name == "all" or len(names) > 1 else study
        # Figures and tables go to a staging folder and replace the earlier ones only when all are written
        # (the chunks are kept in the folder as they finish: a rerun resumes).
        with staged(study_n.out, replaces=RESULT_FILES) as tmp:
            ctx = Context(study_n, Size(quick), tuple(backends), seed_base, results=tmp)
            res = EXPERIMENTS[n](ctx)
            _write_table(res.rows, tmp / "table.csv")
            if res.summary:
                _write_table(res.summary, tmp / "summary.csv")
            if res.extras:
                (tmp / "extras.json").write_text(dumps(res.extras, indent=1, default=float) + "\n")
            config = {"experiment": n, "size": "quick" if quick else "full", "backends": list(backends),
                      "seed_base": seed_base,
                      "scheduler": scheduler, "versions": _versions(backends),
                      "jobs": [{"key": j.key, "network": j.network.name,
                                "population_sizes": {p.name: p.size for p in j.network.populations},
                                "stimulus": j.stimulus.spec, "duration_ms": j.duration_ms, "seeds": list(j.seeds),
                                "backend": j.backend, "transient_ms": j.transient_ms} for j in res.jobs]}
            (tmp / "config.json").write_text(dumps(config, indent=1) + "\n")
            if formats:
                _export_runs(res.jobs, tmp, formats)
            (tmp / "report.json").write_text(dumps([r.to_json() for r in res.report], indent=1,
                                                        default=float) + "\n")
        done[n] = {"report": [r.to_json() for r in res.report],
                   "figures": [str(Path(study_n.out.name if name == "all" else ".") / f) for f in res.figures]}
    return done


def write_report(done: dict, path: Path, quick: bool, seed_base: int = 1) -> None:
    """``report.md``: per experiment, the paper's number beside ours, then the figures."""
    lines = ["# scpg reproduction report", "",
             f"Size: {'quick (test scale)' if quick else 'full (the paper scale)'}; scpg {__version__}; "
             f"seeds from {seed_base}. "
             "Ours: mean ± sd over seeds. 'Band': our reading of the paper's approximate value "
             "(the paper gives no spread); 'verdict': ok or MISS where a band reads the paper's number, "
             "holds or FAILS where a rule checks a claim in words, 'no band' (and ours minus the paper's, the "
             "distance) where the paper gives a number no band reads; 'rhythm': the "
             "fraction of the runs behind the number whose A/B rhythm is healthy (alternation >= 0.9, "
             "no 400 ms without a switch, no tonic or silent half-centre).", ""]
    for name, d in done.items():
        lines += [f"## {name}", "", "| quantity | paper | band | ours | n | rhythm | verdict | note |",
                  "|---|---|---|---|---:|---:|---|---|"]
        for r in d["report"]:
            band = "" if r["paper_band"] is None else f"{r['paper_band'][0]:g}–{r['paper_band'][1]:g}"
            ours = f"{r['ours_mean']:.3g} ± {r['ours_sd']:.2g} {r['unit']}".strip()
            verdict = r.get("verdict") or {True: "ok", False: "MISS", None: ""}[r["within"]]
            if verdict in ("MISS", "FAILS"):
                verdict = f"**{verdict}**"
            elif verdict == "no band" and r.get("distance") is not None:
                verdict = f"no band ({r['distance']:+.3g})"
            h = r.get("healthy_fraction")
            rhythm = "" if h is None else f"{100 * h:.0f} %"
            lines.append(f"| {r['quantity']} | {r['paper']} | {band} | {ours} | {r['n']} | {rhythm} | {verdict} "
                         f"| {r['note']} |")
        lines.append("")
        lines += [f"![{name}]({f})" for f in d["figures"]] + [""]
    path.write_text("\n".join(lines) + "\n")
