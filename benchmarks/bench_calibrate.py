"""What the calibration costs: a whole CMA-ES generation as batched native runs, against the peer.

A generation (``scpg.experiments.calibration.evaluate_generation``) scores ``popsize`` candidates on
every fit condition: the full network at ten Ref rates and with two roles removed, the paper steps,
CPG_AB alone at 100 and 40 cells, each seed's connection pairs drawn once and re-weighted. This script
times one generation (median of repeats) and the same full network on Brian 2 (runtime, numpy target,
same draws) per network-second in the same run, and then ``scpg calibrate`` end to end (``--full``:
the whole calibration, search, selection, ablation and validation on 200 held-out seeds, from an
empty work folder; otherwise ``--quick``).

    python benchmarks/bench_calibrate.py [--repeats 3] [--full] [--result benchmarks/results/calibrate.md]
"""

from __future__ import annotations

import argparse
import importlib.util
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from bench_engine import machine  # noqa: E402
from scpg.backends.registry import get_backend  # noqa: E402
from scpg.experiments.calibration import STEPS_MS, Settings, evaluate_generation  # noqa: E402
from scpg.model import paper_network  # noqa: E402
from scpg.model.presets import calibrated_parameters  # noqa: E402
from scpg.sensors import constant  # noqa: E402


def network_seconds(s: Settings) -> float:
    """Full-network-seconds one generation simulates (CPG_AB networks counted as 0.4 of a full one)."""
    k, d = len(s.fit_seeds), s.duration_ms / 1e3
    full = (len(s.rates_hz) + 2 * len(s.role_rates_hz)) * k * d + k * STEPS_MS / 1e3
    return s.popsize * (full + 0.4 * (k + 0.4 * len(s.size40_seeds)) * d)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--full", action="store_true", help="also time the whole `scpg calibrate` (about 5 min)")
    ap.add_argument("--result", type=Path, default=Path(__file__).parent / "results" / "calibrate.md")
    args = ap.parse_args()
    s = Settings()
    weights = {k: v for k, v in calibrated_parameters().items() if k not in s.fixed()}
    arg = ([weights] * s.popsize, s.to_dict(), list(s.fit_seeds), list(s.size40_seeds))
    evaluate_generation(([weights], *arg[1:]))       # warm-up: numba cache, connection pairs drawn
    gen = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        evaluate_generation(arg)
        gen.append(time.perf_counter() - t0)
    t_gen = statistics.median(gen)
    ns = network_seconds(s)

    net, stim, seeds, dur = paper_network(), constant(90.0, "Hz"), [1, 2], 3000.0
    native, brian = [], []
    for _ in range(args.repeats):
        r = get_backend("native").run(net, stim, dur, seeds)
        native.append(r[0].timings.total_s / (len(seeds) * dur / 1e3))
    if importlib.util.find_spec("brian2"):
        get_backend("brian2").run(net, stim, 200.0, [seeds[0]])
        for _ in range(max(2, args.repeats // 2)):
            t0 = time.perf_counter()
            get_backend("brian2").run(net, stim, dur, seeds)
            brian.append((time.perf_counter() - t0) / (len(seeds) * dur / 1e3))
    runs = {}
    for name, flags in (("quick", ["--quick"]), ("full", [])) if args.full else (("quick", ["--quick"]),):
        out = Path("out/bench-calibrate") / name
        shutil.rmtree(out, ignore_errors=True)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "scpg", "calibrate", *flags, "--scheduler", "inline", "--no-progress",
                        "--out", str(out / "cal.json")], check=True, capture_output=True)
        runs[name] = time.perf_counter() - t0
    lines = ["# Calibration cost", "", f"Machine: {machine()}", "",
             f"One CMA-ES generation ({s.popsize} candidates, every fit condition, about {ns:.0f} full-network-"
             f"seconds): **{t_gen:.1f} s** in one process (numba's threads; median of {args.repeats}: "
             f"{', '.join(f'{x:.1f}' for x in gen)} s), {t_gen / ns * 1e3:.1f} ms per network-second with the "
             "connection re-weighting, the lowering and the measurement included.", "",
             f"The search: {s.trials // s.popsize} generations ({s.trials} trials), about "
             f"{s.trials // s.popsize * t_gen / 60:.1f} min.", "",
             "| engine, full network at Ref 90 Hz, 2 seeds x 3 s | ms per network-second (median) | ratio |",
             "|---|---:|---:|",
             f"| native (numba), a plain run | {statistics.median(native) * 1e3:.2f} | 1 |"]
    if brian:
        ratio = statistics.median(brian) / statistics.median(native)
        lines += [f"| Brian 2 runtime (numpy), same draws | {statistics.median(brian) * 1e3:.1f} | {ratio:.0f}x |", "",
                  f"With Brian 2 as its engine, the search alone would take about "
                  f"{s.trials // s.popsize * ns * statistics.median(brian) / 3600:.1f} h."]
    lines += ["", f"`scpg calibrate --quick` end to end (inline, every stage): {runs['quick']:.1f} s."]
    if "full" in runs:
        lines += ["", f"`scpg calibrate` end to end (inline, from an empty work folder: search, selection, "
                  f"ablation, validation on {len(s.validation_seeds)} held-out seeds): **{runs['full'] / 60:.1f} "
                  "min** (target: 5 min on 2 cores)."]
    lines += ["", "Command: `python benchmarks/bench_calibrate.py --full`"]
    args.result.parent.mkdir(parents=True, exist_ok=True)
    args.result.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
