"""The paper's population-size study at full scale: 10 sizes x 1000 simulations x 5 s (50,000 network-seconds).

Runs ``scpg reproduce population-size`` (embedded Dask LocalCluster, chunks of
100 networks batched in the engine) into a fresh folder, and writes the wall
time, the per-size statistics and the machine to benchmarks/results/study.md.

    python benchmarks/bench_study.py [--workers 2] [--out out/bench-study]
"""

from __future__ import annotations

import argparse
import csv
import shutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from bench_engine import machine  # noqa: E402

from scpg.experiments.reproduce import reproduce  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--out", type=Path, default=Path("out/bench-study"))
    ap.add_argument("--result", type=Path, default=Path(__file__).parent / "results" / "study.md")
    args = ap.parse_args()
    shutil.rmtree(args.out, ignore_errors=True)
    t0 = time.perf_counter()
    done = reproduce("population-size", args.out, quick=False, workers=args.workers, progress=True)
    wall = time.perf_counter() - t0
    summary = list(csv.DictReader(open(args.out / "summary.csv")))
    n = sum(int(s["n"]) for s in summary)
    lines = ["# Population-size study at full scale", "",
             f"Machine: {machine()}", "",
             f"`scpg reproduce population-size` (full): {len(summary)} sizes, {n} simulations of 5 s "
             f"= {n * 5:,} network-seconds of CPG_AB alone, on an embedded Dask LocalCluster.", "",
             f"**Wall time: {wall:.0f} s** (target < 300 s), {wall / (n * 5) * 1e3:.2f} ms per network-second.", "",
             "| size | simulations | mean (Hz) | min (Hz) | max (Hz) | sd (Hz) |", "|---:|---:|---:|---:|---:|---:|"]
    for s in summary:
        lines.append(f"| {s['size']} | {s['n']} | {float(s['mean_hz']):.2f} | {float(s['min_hz']):.2f} | "
                     f"{float(s['max_hz']):.2f} | {float(s['sd_hz']):.2f} |")
    lines += ["", "Report rows:", ""]
    for r in done["population-size"]["report"]:
        lines.append(f"- {r['quantity']}: paper {r['paper']}, ours {r['ours_mean']:.3g} "
                     f"({'within' if r['within'] else 'not within'})")
    lines += ["", "Command: `python benchmarks/bench_study.py`"]
    args.result.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
