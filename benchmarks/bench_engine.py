"""Engine speed: wall time per simulated second of the paper's 450-cell network.

Cases (each the median of several repeats, after one warm-up run that loads the
numba cache): one network with the numba kernel, one with the numpy kernel, and
a batch of 100 seeded networks (numba) on one thread and on every thread (the
batch split into thread groups that draw, set up and simulate in parallel),
interleaved so both see the same machine load. The stimulus is the paper's
0 V / 5 V protocol. Prints a table and writes it, with
the machine description, to benchmarks/results/engine.md.

    python benchmarks/bench_engine.py [--repeats 5] [--seconds 10]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from pathlib import Path

from scpg.backends.native import NativeBackend
from scpg.model import paper_network
from scpg.sensors import paper_protocol


def python_speed_ms(repeats: int = 5) -> float:
    """A yardstick of the machine's speed now: ``sum(range(10**7))`` in this interpreter, ms (median): machines
    that all call themselves "AMD EPYC" differ by 2-3x between sessions, and this tells them apart."""
    import statistics
    import time

    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        sum(range(10**7))
        times.append(time.perf_counter() - t)
    return 1000.0 * statistics.median(times)


def machine() -> str:
    cpu = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numba
    import numpy

    return (f"{cpu}, {os.cpu_count()} logical CPUs, Python {platform.python_version()}, "
            f"numpy {numpy.__version__}, numba {numba.__version__} ({numba.config.NUMBA_NUM_THREADS} threads)")


def time_case(kernel: str, n_networks: int, seconds: float, repeats: int, threads: int | None = None) -> list[float]:
    """Wall times of ``repeats`` runs; ``threads``: numba's threads for this case (restored after)."""
    import numba

    net, stim = paper_network(), paper_protocol("paper-steps")
    be = NativeBackend(kernel, threads=threads)
    before = numba.get_num_threads()
    numba.set_num_threads(threads or before)
    try:
        be.run(net, stim, 200.0, list(range(n_networks)))  # warm-up: compile / load cache
        walls = []
        for r in range(repeats):
            seeds = [1000 * r + k for k in range(n_networks)]
            t0 = time.perf_counter()
            be.run(net, stim, seconds * 1000.0, seeds)
            walls.append(time.perf_counter() - t0)
    finally:
        numba.set_num_threads(before)
    return walls


def time_batch_threads(seconds: float, repeats: int) -> tuple[list[float], list[float]]:
    """A batch of 100 on one thread and on every thread, repeats interleaved: ``(one, all)`` wall times."""
    one, every = [], []
    for _ in range(repeats):
        one += time_case("numba", 100, seconds, 1, threads=1)
        every += time_case("numba", 100, seconds, 1)
    return one, every


def kernel_scaling(repeats: int = 5) -> tuple[float, float]:
    """The compiled kernel alone on a batch of 100 (fixed input spikes, no Python between networks:
    numba's ``prange``), 1 thread against every thread: ``(one, every)`` median seconds for 3000 steps.
    How far two virtual cores go on the kernel alone."""
    import numba
    import numpy as np

    from scpg.backends.native.engine import NativeSession
    from scpg.backends.native.kernels import advance_numba

    session = NativeSession(paper_network(), list(range(100)))
    src = (np.random.default_rng(0).random((100, 1000, session.batch.n_sources)) < 0.09).astype(np.uint8)
    events = session._event_buffers(1000)
    before = numba.get_num_threads()
    times = {1: [], before: []}
    try:
        for _ in range(repeats + 1):
            for th in times:
                numba.set_num_threads(th)
                t0 = time.perf_counter()
                for _ in range(3):
                    events[2][:] = 0
                    advance_numba(session.batch, session.state, src, session._scratch[:, :1000], events)
                times[th].append(time.perf_counter() - t0)
    finally:
        numba.set_num_threads(before)
    return statistics.median(times[1][1:]), statistics.median(times[before][1:])


def time_large(size: int = 1600, seconds: int = 3) -> tuple[int, float, float, float]:
    """One network of ``size`` cells per LIF population at Ref 90 Hz:
    ``(synapses, events per s, ns per event, ns per event of the synaptic part)``.

    The first time is that of ``NativeSession.advance`` (neurons, Poisson draws and synapses
    together), an upper bound on the synaptic part. The synaptic part subtracts the time of the
    same cells and draws without projections (the neuron update is branch-free, so its cost does
    not depend on the activity), interleaved with the first.
    """
    from dataclasses import replace

    import numpy as np

    from scpg.backends.native.engine import NativeSession

    net = paper_network().with_population_size(size, ("A", "B", "P1", "P2"))
    session = NativeSession(net, [1])
    bare = NativeSession(replace(net, projections=()), [1])
    degree = np.diff(session.batch.indptr[0])
    session.advance(200, rate_hz=90.0)
    bare.advance(200, rate_hz=90.0)
    times, bare_times, events = [], [], []
    for _ in range(seconds):
        t0 = time.perf_counter()
        out = session.advance(1000, rate_hz=90.0)[0]
        times.append(time.perf_counter() - t0)
        events.append(float((out.sum(axis=0) * degree).sum()))
        t0 = time.perf_counter()
        bare.advance(1000, rate_hz=90.0)
        bare_times.append(time.perf_counter() - t0)
    t, e, tb = statistics.median(times), statistics.median(events), statistics.median(bare_times)
    return len(session.batch.targets), e, t / e * 1e9, (t - tb) / e * 1e9


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per network")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "engine.md")
    args = ap.parse_args()
    import numba

    cases = [("numba, 1 network", "numba", 1), ("numpy, 1 network", "numpy", 1)]
    rows = []
    one, every = time_batch_threads(args.seconds, max(3, args.repeats // 2 + 1))
    batch_walls = {"numba, batch of 100, 1 thread": one,
                   f"numba, batch of 100, {numba.get_num_threads()} threads": every}
    for label, kernel, n in cases + [(k, "numba", 100) for k in batch_walls]:
        reps = args.repeats
        walls = batch_walls[label] if label in batch_walls else time_case(kernel, n, args.seconds, reps)
        med = statistics.median(walls)
        per_net_s = med / (n * args.seconds)
        rows.append((label, n, med, per_net_s * 1e3, args.seconds * n / med, walls))
        print(f"{label:22s} median {med:7.3f} s  {per_net_s * 1e3:7.3f} ms per network-second  "
              f"{args.seconds * n / med:8.1f} x real time", flush=True)
    k_one, k_every = kernel_scaling()
    print(f"kernel alone, batch of 100: {k_one:.3f} s on 1 thread, {k_every:.3f} s on {numba.get_num_threads()}: "
          f"{k_one / k_every:.2f}x", flush=True)
    n_syn, ev, ns, ns_syn = time_large(seconds=5)
    print(f"N = 1600 per population: {n_syn} synapses, {ev:.3g} events per s, {ns:.2f} ns per event "
          f"({ns_syn:.2f} the synaptic part)", flush=True)
    by = {r[0]: r for r in rows}
    batch_all = by[f"numba, batch of 100, {numba.get_num_threads()} threads"]
    study_s = 50_000 * batch_all[3] * 1e-3
    scaling = statistics.median(one) / statistics.median(every)
    lines = [
        "# Engine benchmark", "",
        f"Machine: {machine()}", "",
        f"Network: the paper preset (A, B, P1, P2 of 100 cells, Ref of 50), dt = 1 ms, "
        f"stimulus paper-steps, {args.seconds:g} simulated s per network; median of repeats; "
        "times include building connections, compiling the batch and extracting spikes.", "",
        "| case | networks | median wall (s) | ms per network-second | x real time | repeats (s) |",
        "|---|---:|---:|---:|---:|---|",
    ]
    for label, n, med, ms, rt, walls in rows:
        lines.append(f"| {label} | {n} | {med:.3f} | {ms:.3f} | {rt:.0f} | {', '.join(f'{w:.3f}' for w in walls)} |")
    lines += ["",
              f"numba / numpy speed-up (1 network): {by['numpy, 1 network'][2] / by['numba, 1 network'][2]:.1f}x",
              f"Batch of 100 on {numba.get_num_threads()} threads against 1 thread: **{scaling:.2f}x** "
              "(target >= 1.8x on 2 threads). "
              f"For comparison, the compiled kernel alone on the same batch (fixed input spikes, numba's prange, "
              f"no Python) runs {k_one / k_every:.2f}x faster on {numba.get_num_threads()} threads than on 1: two "
              "virtual cores do not double even the kernel (shared caches and memory, or the host), and the batch "
              "gains more only because one thread's setup overlaps the other's kernel.",
              f"N = 1600 cells per population (the large case): {n_syn} synapses, {ev:.3g} synaptic events per "
              f"simulated s at Ref 90 Hz, {ns:.2f} ns per event with the neurons and draws included, "
              f"**{ns_syn:.2f} ns per event for the synaptic part** (the same cells and draws without projections "
              "subtracted; medians of 5 simulated s; target <= 1.2 ns).",
              f"Projected population-size study (50,000 network-seconds) at the batch rate: {study_s:.0f} s "
              "(target < 300 s on 2 cores).",
              "Issue targets: one network >= 200x real time (<= 5 ms per simulated second); "
              "Brian 2 figures quoted by the issue (not measured here): standalone ~5 ms, runtime ~360 ms "
              "per simulated second.", "",
              "Command: `python benchmarks/bench_engine.py`"]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
