"""Paper-style figures: raster of every population, population rates, Ref rate, CPG frequency."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from scpg.analysis.rates import population_rate
from scpg.analysis.summary import time_resolved_frequency
from scpg.model.network import HALF_CENTRE
from scpg.results import SimulationResult

#: The run figure's layout (10 x 8 in): room for the population labels, both twin axes and the title.
RUN_MARGINS = {"left": 0.1, "right": 0.92, "bottom": 0.065, "top": 0.955, "hspace": 0.12}

COLOURS = {"A": "tab:blue", "B": "tab:orange", "P1": "tab:green", "P2": "tab:red", "Ref": "tab:gray"}


def figure(nrows: int = 1, ncols: int = 1, figsize=(6.4, 4.8), **subplots):
    """A new ``(Figure, axes)``, not registered with pyplot: no backend is chosen, no global state touched.

    ``subplots`` go to :meth:`matplotlib.figure.Figure.subplots` (``sharex``, ``gridspec_kw``, ...).
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **subplots)


def save_figure(fig, path: str | Path, dpi: int = 130, margins: dict | None = None) -> Path:
    """Lay out and write ``fig`` as PNG (a :class:`~matplotlib.figure.Figure` renders with Agg by itself).

    ``margins`` (``Figure.subplots_adjust`` fractions) fix the layout instead of ``tight_layout``, which
    measures every label first (a third of a figure's time). PNG at zlib level 1: a fifth of the encoding time.
    """
    if margins is None:
        fig.tight_layout()
    else:
        fig.subplots_adjust(**margins)
    fig.savefig(path, dpi=dpi, pil_kwargs={"compress_level": 1})
    return Path(path)


def plot_run(result: SimulationResult, path: str | Path, title: str | None = None,
             frequency: dict[str, np.ndarray] | None = None) -> Path:
    """Raster + population rate (top), Ref rate (middle), CPG_AB frequency (bottom); saved as PNG.

    ``frequency`` is :func:`~scpg.analysis.summary.time_resolved_frequency` of the run, if already computed.
    """
    spikes = result.spikes
    names = list(spikes.slices)
    has_cpg = result.network.has_half_centre
    fig, axes = figure(3 if has_cpg else 2, 1, figsize=(10, 8), sharex=True,
                             gridspec_kw={"height_ratios": [4, 1, 1.4][: 3 if has_cpg else 2]})
    ax = axes[0]
    sources = {p.name for p in result.network.populations if p.is_source}
    for name in names:
        t, idx = spikes.population(name)
        start = spikes.slices[name][0]
        # A Poisson source at 171 Hz on 50 cells is a solid block of dots: show every 5th cell, lighter.
        keep = (idx % 5 == 0) if name in sources else slice(None)
        ax.plot(t[keep], idx[keep] + start, ls="", marker=".", ms=2.0, mew=0, color=COLOURS.get(name, "k"),
                rasterized=True, alpha=0.5 if name in sources else 1.0)   # markers: 5x faster than scatter
    ax.set_yticks([sum(spikes.slices[n]) / 2 for n in names], names)  # one tick per population
    ax.set_yticklabels([f"{n}\n(1 cell in 5)" if n in sources else n for n in names])
    for tick, name in zip(ax.get_yticklabels(), names):
        tick.set_color(COLOURS.get(name, "k"))
    ax.set_ylim(0, max(s[1] for s in spikes.slices.values()))
    twin = ax.twinx()
    for name in HALF_CENTRE:
        if name in names:
            c, r = population_rate(spikes.population(name)[0], spikes.size(name), spikes.duration_ms, 1.0, 5.0)
            twin.plot(c, r, color=COLOURS[name], lw=0.8, alpha=0.7, label=f"{name} rate per cell")
    twin.set_ylabel("rate per cell (Hz)")
    if twin.lines:
        twin.legend(loc="upper right", fontsize=7)
    stim = result.stimulus     # the schedule's breakpoints (and the end): a step line needs no more points
    t_ms = np.unique(np.append(np.asarray(stim.times_ms)[np.asarray(stim.times_ms) < spikes.duration_ms],
                               spikes.duration_ms))
    axes[1].step(t_ms, stim.rate_hz_at(t_ms), where="post", color="tab:gray", label="Ref rate")
    axes[1].set_ylabel("Ref rate (Hz)")
    if stim.unit.value == "V" and len(t_ms):      # the sensor's reading, in volts, beside the rate it maps to
        volts = np.asarray(stim.values)[np.searchsorted(stim.times_ms, t_ms, side="right") - 1]
        sensor = axes[1].twinx()
        sensor.step(t_ms, volts, where="post", color="tab:orange", lw=0.9, ls="--", label="sensor")
        sensor.set_ylabel("sensor (V)", color="tab:orange")
        sensor.set_ylim(-0.2, 5.2)
    if has_cpg:
        f = frequency if frequency is not None else time_resolved_frequency(spikes)
        axes[2].plot(f["instant_t_ms"], f["instant_hz"], ".", ms=3, color="tab:purple", label="1 / onset interval")
        axes[2].plot(f["window_t_ms"], f["window_hz"], color="k", lw=1.2, label="bursts/s, 500 ms window")
        top = max(40.0, 1.5 * float(np.max(f["window_hz"], initial=0.0)))
        axes[2].set_ylim(0, top)  # coincident A/B onsets give 1 / (1 ms) points off the scale
        axes[2].set_ylabel("CPG_AB freq. (Hz)")
        axes[2].legend(loc="upper right", fontsize=7)
    axes[-1].set_xlabel("time (ms)")
    axes[0].set_title(title or f"{result.network.name}, {result.stimulus.spec or 'stimulus'}, "
                               f"{result.backend}, seed {result.seed}")
    return save_figure(fig, path, dpi=110, margins=RUN_MARGINS)
