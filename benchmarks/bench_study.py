"""The paper's population-size study at full scale: 10 sizes x 1000 simulations x 5 s (50,000 network-seconds).

Runs ``scpg reproduce population-size`` (embedded Dask LocalCluster, chunks of
100 networks batched in the engine) into a fresh folder ``--repeats`` times, and
writes the median wall time, the per-size statistics and the machine to
benchmarks/results/study.md.

The share of the CPU time spent outside simulating and measuring (cluster
start-up, worker imports, scheduling, pickling, writing chunks) is estimated from
a sample: every ``--sample``-th chunk is simulated and measured again, in as many
processes at once as the study has workers (each one thread, as a worker runs:
the same contention for the cores and caches), timing the simulation and the
measurement separately in CPU time; scaled to all chunks, that is the study's
compute in CPU-seconds, against the CPU time the study's processes used (user +
system) and against the wall time times the workers.

``--before SRC`` also times another checkout's ``src`` folder (e.g. a worktree of an older
commit) in the same run, interleaved, each study from the shell (``python -m scpg reproduce``).

    python benchmarks/bench_study.py [--workers 2] [--repeats 3] [--out out/bench-study] [--before OLD/src]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from bench_engine import machine, python_speed_ms  # noqa: E402
from scpg.experiments.reproduce import Context, Size, population_size_jobs  # noqa: E402
from scpg.studies import StudyContext  # noqa: E402


def _study_jobs() -> list:
    return population_size_jobs(Context(StudyContext(Path("."), "inline", progress=False), Size(False),
                                        ("native",)))[2]


def _compute_share(picked: list[int]) -> tuple[float, float]:
    """Simulate and measure the chunks ``picked`` (indices) in this process, one thread: CPU s of each."""
    import numba

    from scpg.backends.native import NativeBackend
    from scpg.experiments.jobs import MEASURES

    numba.set_num_threads(1)     # as on a worker (NUMBA_NUM_THREADS=1)
    jobs = _study_jobs()
    backend = NativeBackend()
    backend.run(jobs[0].network, jobs[0].stimulus, 200.0, list(jobs[0].seeds[:2]))   # warm-up
    t_sim = t_measure = 0.0
    for i in picked:
        job = jobs[i]
        t0 = time.thread_time()
        results = backend.run(job.network, job.stimulus, job.duration_ms, list(job.seeds))
        t1 = time.thread_time()
        for r in results:
            MEASURES[job.measure](r, job)
        t_sim += t1 - t0
        t_measure += time.thread_time() - t1
    return t_sim, t_measure


def sample_compute(sample: int, workers: int) -> tuple[float, float, int, int]:
    """Simulate and measure every ``sample``-th chunk, split over ``workers`` processes running at once:
    ``(simulate CPU s, measure CPU s, chunks timed, chunks)``."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    n = len(_study_jobs())
    picked = list(range(0, n, sample))
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        parts = list(pool.map(_compute_share, [picked[k::workers] for k in range(workers)]))
    return sum(p[0] for p in parts), sum(p[1] for p in parts), len(picked), n


def shell_study(src: str, out: Path, workers: int | None) -> tuple[float, float]:
    """``(wall s, CPU s)`` of the full study from the shell with ``src`` first on the path, into a fresh ``out``;
    the CPU time is user + system of the command and every process under it (the cluster's workers)."""
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "scpg", "reproduce", "population-size", "--out", str(out), "--no-progress"]
    if workers:
        cmd += ["--workers", str(workers)]
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env={**os.environ, "PYTHONPATH": src}, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sample", type=int, default=10, help="time every n-th chunk again in-process")
    ap.add_argument("--out", type=Path, default=Path("out/bench-study"))
    ap.add_argument("--result", type=Path, default=Path(__file__).parent / "results" / "study.md")
    ap.add_argument("--before", help="another checkout's src folder, timed in the same run")
    args = ap.parse_args()
    ap_before = args.before
    src = str(Path(__file__).resolve().parents[1] / "src")
    walls, cpus, before = [], [], []
    for _ in range(args.repeats):
        wall, cpu = shell_study(src, args.out, args.workers)
        walls.append(wall)
        cpus.append(cpu)
        print(f"study wall {wall:.1f} s, CPU {cpu:.1f} s", flush=True)
        if ap_before:
            before.append(shell_study(ap_before, args.out.with_name(args.out.name + "-before"), args.workers)[0])
            print(f"before: study wall {before[-1]:.1f} s", flush=True)
    wall, cpu = statistics.median(walls), statistics.median(cpus)
    workers = args.workers or min(2, os.cpu_count() or 1)
    t_sim, t_measure, n_timed, n_chunks = sample_compute(args.sample, workers)
    scale = n_chunks / n_timed
    compute = (t_sim + t_measure) * scale
    outside = 1.0 - compute / (wall * workers)
    outside_cpu = 1.0 - compute / cpu
    summary = list(csv.DictReader(open(args.out / "summary.csv")))
    report = json.loads((args.out / "report.json").read_text())
    n = sum(int(s["n"]) for s in summary)
    lines = ["# Population-size study at full scale", "",
             f"Machine: {machine()}; `sum(range(10**7))` takes {python_speed_ms():.0f} ms here (the machine's speed "
             "in this run).", "",
             "Every study is run from the shell (`python -m scpg reproduce population-size`, interpreter start and "
             "imports included), this version's and `--before`'s interleaved.", "",
             f"`scpg reproduce population-size` (full): {len(summary)} sizes, {n} simulations of 5 s "
             f"= {n * 5:,} network-seconds of CPG_AB alone, on an embedded Dask LocalCluster.", "",
             f"**Wall time: {wall:.1f} s** (median of {len(walls)}: {', '.join(f'{w:.1f}' for w in walls)} s; "
             f"issue 29's target <= 15 s on 2 cores), {wall / (n * 5) * 1e3:.2f} ms per network-second.", "",
             *([f"Before (another checkout, `--before`, interleaved with the runs above): median "
                f"{statistics.median(before):.1f} s ({', '.join(f'{w:.1f}' for w in before)} s): this version takes "
                f"{wall / statistics.median(before):.2f} of its time.", ""] if before else []),
             f"Compute, from {n_timed} of the {n_chunks} chunks timed again (CPU time, {workers} processes at once "
             f"of one thread each, as the workers run) and scaled: simulating "
             f"{t_sim * scale:.1f} CPU-s, measuring {t_measure * scale:.1f} CPU-s, {compute:.1f} CPU-s in all, against "
             f"{wall * workers:.1f} CPU-s of wall time on {workers} workers: **{100 * outside:.0f} % of the study's "
             "CPU time is spent outside simulating and measuring** (cluster start-up, worker imports, scheduling, "
             "pickling, writing chunks) counted against both cores for the whole wall time; against the CPU time "
             f"the processes used (user + system, the command and its workers: median {cpu:.1f} CPU-s), "
             f"**{100 * outside_cpu:.0f} %**.", "",
             "| size | simulations | mean (Hz) | min (Hz) | max (Hz) | sd (Hz) |", "|---:|---:|---:|---:|---:|---:|"]
    for s in summary:
        lines.append(f"| {s['size']} | {s['n']} | {float(s['mean_hz']):.2f} | {float(s['min_hz']):.2f} | "
                     f"{float(s['max_hz']):.2f} | {float(s['sd_hz']):.2f} |")
    lines += ["", "Report rows:", ""]
    for r in report:
        lines.append(f"- {r['quantity']}: paper {r['paper']}, ours {r['ours_mean']:.3g} "
                     f"({'within' if r['within'] else 'not within'})")
    lines += ["", "Command: `python benchmarks/bench_study.py" + (" --before OLD/src" if before else "") + "`"]
    args.result.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
