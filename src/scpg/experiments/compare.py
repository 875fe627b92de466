"""Agreement between backends: spike for spike, and over the paper's Ref sweep.

Two questions, the paper's section 3.3 and its comparison figure:

1. Given identical draws (connections, initial V, input spikes), do two backends
   produce the same spikes? :func:`spike_agreement` says until when they are
   identical and how many spikes they share afterwards.
2. Over Ref = 0 -> 180 Hz and several seeds, does the CPG_AB frequency follow the
   same curve? :func:`ref_sweep` measures it; :func:`sweep_statistics` gives the
   Pearson r of each backend's mean curve against the first backend's (paper:
   r = 0.905 between Brian 2 and SpiNNaker).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from scpg.analysis.summary import cpg_frequency_hz
from scpg.backends.isolated import backend_for
from scpg.backends.registry import check_installed
from scpg.errors import ConfigError, check_number
from scpg.flags import comma_items, option
from scpg.model.network import HALF_CENTRE, Network
from scpg.model.presets import preset
from scpg.plotting import figure, save_figure
from scpg.records import dumps
from scpg.results import SpikeData
from scpg.sensors.schedule import Stimulus, constant, steps

#: Ref silent in the first 10 ms (pyNN.nest cannot send first-step source spikes), then 90 Hz.
#: Network transient excluded from the sweep's frequencies, and the length of the spike agreement run, ms.
TRANSIENT_MS = 300.0
AGREEMENT_MS = 1000.0


def _known_backends() -> str:
    from scpg.backends.registry import available_backends

    return ", ".join(available_backends())


def _presets() -> str:
    from scpg.model.presets import PRESETS

    return ", ".join(PRESETS)


@dataclass(frozen=True)
class CompareOptions:
    """What ``scpg compare`` was asked (its flags, one per field): the backends (comma-separated, the first the
    reference), the Ref rates (``start:stop:step`` or a list, Hz), ``seeds`` per rate from ``seed``, the
    simulated time per run, the transient and the agreement run (ms), the network preset."""

    backends: str = field(default="native,brian2", metadata=option(
        lambda: f"comma-separated, the first is the reference (default native,brian2); known: {_known_backends()}"))
    rates: str = field(default="0:180:20", metadata=option(
        "Ref rates in Hz: start:stop:step or a list (default 0:180:20)"))
    seeds: int = field(default=4, metadata=option("seeds per rate"))
    seed: int = field(default=1, metadata=option("first seed"))
    duration_ms: float = field(default=3000.0, metadata=option("simulated time per run"))
    transient_ms: float = field(default=TRANSIENT_MS, metadata=option("excluded from the frequency"))
    agreement_ms: float = field(default=AGREEMENT_MS, metadata=option("length of the spike agreement run"))
    preset: str = field(default="paper", metadata=option(lambda: f"network preset: {_presets()} (default paper)"))

    def __post_init__(self) -> None:
        check_number("seeds", self.seeds, low=1, high=10_000, integer=True)
        check_number("seed", self.seed, low=0, high=2**63, integer=True)
        for name in ("duration_ms", "transient_ms", "agreement_ms"):     # each named as itself, before any work
            check_number(name, getattr(self, name), low=0.0, low_open=name != "transient_ms", high=1e8, unit="ms")
        if self.transient_ms >= self.duration_ms:
            raise ConfigError(f"transient_ms = {self.transient_ms:g} is not allowed; allowed: less than duration_ms "
                              f"= {self.duration_ms:g}")
        self.backend_names                    # checked here: no empty item, none twice

    @property
    def backend_names(self) -> list[str]:
        return list(comma_items("backends", self.backends))

    @property
    def seed_list(self) -> list[int]:
        return list(range(self.seed, self.seed + self.seeds))


AGREEMENT_STIMULUS = steps([0.0, 10.0], [0.0, 90.0], "Hz")
SWEEP_FIELDS = ("backend", "ref_rate_hz", "seed", "frequency_hz", "rate_a_hz", "rate_b_hz", "wall_time_s")


#: The most rates a ``start:stop:step`` range may give (a step of 1e-9 Hz would ask for 10^12).
MAX_RATES = 10_000


def parse_rates(text: str, field: str = "rates") -> list[float]:
    """``"0:180:20"`` (start:stop:step, stop included) or ``"0,40,171"`` (no empty item, each rate once), in Hz;
    errors name ``field``."""
    from scpg.flags import comma_items

    text = text.strip()
    items = text.split(":") if ":" in text else comma_items(field, text, "rates in Hz") or ()   # empty, twice: named
    try:
        parts = [float(x) for x in items]
        if ":" in text:
            start, stop, step = parts
    except ValueError:     # a word, or not three parts
        raise ConfigError(f"{field} = {text!r} is not allowed; allowed: start:stop:step or a comma list, "
                          "in Hz") from None
    if ":" in text:
        for name, v in (("start", start), ("stop", stop)):
            check_number(f"{field} {name}", v, low=0.0, high=1000.0, unit="Hz")
        check_number(f"{field} step", step, low=0.0, low_open=True, high=1e4, unit="Hz")
        n = int(math.floor((stop - start) / step + 1e-9)) + 1
        if n > MAX_RATES:
            raise ConfigError(f"{field} = {text!r} gives {n} rates; allowed: at most {MAX_RATES}")
        values = [start + k * step for k in range(max(n, 0))]
    else:
        values = parts
    if not values:
        raise ConfigError(f"{field} = {text!r} gives no rate; allowed: at least one rate in [0, 1000] Hz")
    for v in values:
        check_number(field, v, low=0.0, high=1000.0, unit="Hz")
    if len(set(values)) < len(values):
        raise ConfigError(f"{field} = {text!r} names a rate twice; allowed: each rate once")
    return values


def _sorted_events(s: SpikeData) -> tuple[np.ndarray, np.ndarray]:
    order = np.lexsort((s.senders, s.times_ms))
    return s.times_ms[order], s.senders[order]


def spike_agreement(a: SpikeData, b: SpikeData, tolerance_ms: float = 0.0) -> dict:
    """How two runs of the same draws agree.

    Returns ``identical_until_ms`` (time of the first spike present in one run and
    not the other, or the duration), ``n_a``, ``n_b``, ``shared_fraction`` (spikes
    matched within ``tolerance_ms`` by the same cell, over the larger count) and
    spike counts per population.
    """
    ta, ca = _sorted_events(a)
    tb, cb = _sorted_events(b)
    n = min(len(ta), len(tb))
    same = (np.abs(ta[:n] - tb[:n]) <= 1e-9) & (ca[:n] == cb[:n])
    first = int(np.argmin(same)) if n and not same.all() else n
    if first < n:
        until = float(min(ta[first], tb[first]))
    elif len(ta) != len(tb):
        until = float((ta if len(ta) > n else tb)[n])
    else:
        until = float(a.duration_ms)
    matched = 0
    for cell in np.union1d(ca, cb):
        x, y = ta[ca == cell], tb[cb == cell]
        if len(x) and len(y):
            j = np.clip(np.searchsorted(y, x), 1, len(y) - 1) if len(y) > 1 else np.zeros(len(x), int)
            near = np.minimum(np.abs(y[j] - x), np.abs(y[np.maximum(j - 1, 0)] - x))
            matched += min(int(np.sum(near <= tolerance_ms + 1e-9)), len(y))
    return {
        "identical_until_ms": until,
        "identical": bool(until >= a.duration_ms and len(ta) == len(tb)),
        "n_a": int(len(ta)), "n_b": int(len(tb)),
        "shared_fraction": matched / max(len(ta), len(tb), 1),
        "tolerance_ms": tolerance_ms,
        "counts_a": {p: a.count(p) for p in a.slices},
        "counts_b": {p: b.count(p) for p in b.slices},
    }


def ref_sweep(backends: Sequence[str], rates_hz: Sequence[float], seeds: Sequence[int], duration_ms: float,
              transient_ms: float = 300.0, network: Network | None = None,
              on_row: Callable[[dict], None] | None = None) -> list[dict]:
    """CPG_AB frequency (A+B bursts/s after ``transient_ms``) per backend, constant Ref rate and seed."""
    network = network or preset("paper")
    check_number("transient_ms", transient_ms, low=0.0, high=duration_ms, high_open=True, unit="ms")
    rows = []
    for name in backends:
        backend = backend_for(name)
        for rate in rates_hz:
            results = backend.run(network, constant(rate, "Hz"), duration_ms, list(seeds))
            for r in results:
                s = r.spikes
                row = {"backend": name, "ref_rate_hz": float(rate), "seed": r.seed,
                       "frequency_hz": cpg_frequency_hz(s, transient_ms),
                       "rate_a_hz": s.count(HALF_CENTRE[0]) / s.size(HALF_CENTRE[0]) / (duration_ms * 1e-3),
                       "rate_b_hz": s.count(HALF_CENTRE[1]) / s.size(HALF_CENTRE[1]) / (duration_ms * 1e-3),
                       "wall_time_s": r.wall_time_s}
                rows.append(row)
                if on_row:
                    on_row(row)
    return rows


def sweep_statistics(rows: Sequence[dict]) -> dict:
    """Mean and sd per backend and rate; Pearson r of each mean curve against the first backend's."""
    from scipy.stats import pearsonr

    backends = list(dict.fromkeys(r["backend"] for r in rows))
    rates = sorted({r["ref_rate_hz"] for r in rows})
    curves = {}
    for name in backends:
        mean, sd = [], []
        for rate in rates:
            f = np.array([r["frequency_hz"] for r in rows if r["backend"] == name and r["ref_rate_hz"] == rate])
            mean.append(float(f.mean()))
            sd.append(float(f.std(ddof=1)) if len(f) > 1 else 0.0)
        curves[name] = {"mean_hz": mean, "sd_hz": sd}
    ref = backends[0]
    pearson = {}
    for name in backends[1:]:
        x, y = np.array(curves[ref]["mean_hz"]), np.array(curves[name]["mean_hz"])
        pearson[name] = float(pearsonr(x, y)[0]) if len(rates) > 2 and x.std() > 0 and y.std() > 0 else float("nan")
    return {"rates_hz": rates, "reference": ref, "curves": curves, "pearson_r": pearson}


def plot_sweep(stats: dict, path: str | Path, title: str = "CPG_AB frequency over the Ref sweep") -> Path:
    """The paper's comparison figure: mean +- sd of the CPG frequency per backend against the Ref rate."""

    fig, ax = figure(figsize=(6.5, 4))
    rates = np.array(stats["rates_hz"])
    n = len(stats["curves"])
    step = float(np.min(np.diff(rates))) if len(rates) > 1 else 1.0
    styles = [("o", "-"), ("s", "--"), ("^", ":"), ("D", "-.")]
    for k, (name, c) in enumerate(stats["curves"].items()):
        m, sd = np.array(c["mean_hz"]), np.array(c["sd_hz"])
        r = stats["pearson_r"].get(name)
        label = name if r is None else f"{name} (r = {r:.3f} vs {stats['reference']})"
        # A frequency is >= 0: the lower bar stops at 0. Identical curves stay visible side by side
        # (each backend shifted by a few % of the rate step, its own marker and line).
        shift = (k - (n - 1) / 2) * 0.06 * step
        marker, line = styles[k % len(styles)]
        ax.errorbar(rates + shift, m, yerr=[np.minimum(sd, m), sd], marker=marker, ls=line, ms=4, capsize=2,
                    label=label, mfc="none" if k else None)
    ax.set_ylim(bottom=0)
    ax.set_xlabel("Ref rate (Hz)")
    ax.set_ylabel("CPG_AB frequency (Hz)")
    ax.set_title(title)
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def compare(backends: Sequence[str], rates_hz: Sequence[float], seeds: Sequence[int], duration_ms: float,
            out: str | Path, transient_ms: float = TRANSIENT_MS, agreement_ms: float = AGREEMENT_MS,
            agreement_stimulus: Stimulus | None = None, network: Network | None = None,
            progress: Callable[[str], None] | None = None) -> dict:
    """Spike agreement on the first seed, then the Ref sweep; writes compare.json, sweep.csv, sweep.png, table.md."""
    if len(backends) < 2:
        raise ConfigError(f"backends = {','.join(backends)!r} is not allowed; allowed: at least two backends")
    for name in backends:
        check_installed(name)  # fail fast (missing extra) before any simulation, importing no simulator
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    network = network or preset("paper")
    stim = agreement_stimulus or AGREEMENT_STIMULUS
    say = progress or (lambda m: None)
    runs, rows = {}, []
    with open(out / "sweep.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=SWEEP_FIELDS)
        writer.writeheader()
        for name in backends:
            say(f"{name}: agreement run ({agreement_ms:g} ms) and sweep ({len(rates_hz)} rates x {len(seeds)} seeds)")
            runs[name] = backend_for(name).run(network, stim, agreement_ms, [seeds[0]])[0]
            backend_rows = ref_sweep([name], rates_hz, seeds, duration_ms, transient_ms, network)
            writer.writerows(backend_rows)
            fh.flush()
            rows.extend(backend_rows)
    ref = backends[0]
    agreement = {name: spike_agreement(runs[ref].spikes, runs[name].spikes, tolerance_ms=network.dt)
                 for name in backends[1:]}
    stats = sweep_statistics(rows)
    plot_sweep(stats, out / "sweep.png")
    record = {"backends": list(backends), "seeds": list(seeds), "duration_ms": duration_ms,
              "transient_ms": transient_ms, "agreement_ms": agreement_ms,
              "agreement_stimulus": stim.spec, "agreement": agreement, "sweep": stats,
              "timings_s": {n: (runs[n].timings.to_json() if runs[n].timings else {"total_s": runs[n].wall_time_s})
                            for n in backends}}
    record["run_time_ratios"] = run_time_ratios(record["timings_s"], ref)
    (out / "compare.json").write_text(dumps(record, indent=1, default=float) + "\n")
    (out / "table.md").write_text(sweep_table(stats) + "\n\n" + timing_table(record["timings_s"], ref) + "\n")
    return record


def run_time_ratios(timings_s: dict, reference: str) -> dict:
    """Each backend's simulation loop against ``reference``'s, like with like: wall time over wall time
    (``run_s``), CPU time over CPU time (``run_cpu_s``); a kind a backend did not measure is None."""
    ref = timings_s[reference]
    return {name: {kind: (t[kind] / ref[kind] if t.get(kind) is not None and ref.get(kind) else None)
                   for kind in ("run_s", "run_cpu_s")} for name, t in timings_s.items()}


def timing_table(timings_s: dict, reference: str) -> str:
    """Markdown table: each backend's loop in wall and CPU ms, and each as a multiple of ``reference``'s."""
    ratios = run_time_ratios(timings_s, reference)

    def ms(v):
        return "—" if v is None else f"{1e3 * v:.1f}"

    def times(v):
        return "—" if v is None else f"{v:.2f}×"

    lines = [f"| backend | run_s wall (ms) | run_cpu_s CPU (ms) | wall ÷ {reference} | CPU ÷ {reference} |",
             "|---|---:|---:|---:|---:|"]
    for name, t in timings_s.items():
        lines.append(f"| {name} | {ms(t.get('run_s'))} | {ms(t.get('run_cpu_s'))} | {times(ratios[name]['run_s'])} | "
                     f"{times(ratios[name]['run_cpu_s'])} |")
    return "\n".join(lines)


def sweep_table(stats: dict) -> str:
    """Markdown table: Ref rate, then mean +- sd per backend; Pearson r in the last row."""
    names = list(stats["curves"])
    lines = ["| Ref (Hz) | " + " | ".join(f"{n} (Hz)" for n in names) + " |",
             "|---:|" + "---:|" * len(names)]
    for k, rate in enumerate(stats["rates_hz"]):
        cells = [f"{stats['curves'][n]['mean_hz'][k]:.2f} ± {stats['curves'][n]['sd_hz'][k]:.2f}" for n in names]
        lines.append(f"| {rate:g} | " + " | ".join(cells) + " |")
    lines.append("| Pearson r vs " + stats["reference"] + " | "
                 + " | ".join("—" if n == stats["reference"] else f"{stats['pearson_r'][n]:.3f}" for n in names) + " |")
    return "\n".join(lines)
