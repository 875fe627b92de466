"""The calibration's report: the Pareto front figure, calibration.md and the record written whole."""

from __future__ import annotations

from pathlib import Path

from scpg.experiments.calibration.ablation import AblationRow
from scpg.experiments.calibration.objective import Trial, scalar
from scpg.experiments.calibration.settings import Settings
from scpg.records import dumps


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
    write_atomic(Path(path), dumps(record, indent=1) + "\n")
