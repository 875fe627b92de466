"""Writing spikes against simulating them: cost per simulated second of the paper network.

One long run (the paper's network, Ref at 90 Hz: every population active), then the same
spikes written with ``np.savez`` (the default of ``scpg run``) and ``np.savez_compressed``
(``--compress-spikes``), each the median of several repeats, beside the run phase of the
simulation. Prints a table and writes it, with the machine, to benchmarks/results/write.md.

    python benchmarks/bench_write.py [--seconds 60] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from bench_engine import machine
from scpg.backends.registry import get_backend
from scpg.model import paper_network
from scpg.results import SpikeData
from scpg.sensors.schedule import constant


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "write.md")
    args = ap.parse_args()
    net, stim, ms = paper_network(), constant(90.0, "Hz"), args.seconds * 1000.0
    get_backend("native").run(net, stim, 200.0, [1])   # warm-up: numba cache
    runs = [get_backend("native").run(net, stim, ms, [1])[0] for _ in range(args.repeats)]
    spikes: SpikeData = runs[0].spikes
    sim = statistics.median(r.timings.run_s for r in runs)
    rows = [("simulate (run phase)", sim, None)]
    with tempfile.TemporaryDirectory() as tmp:
        for label, compressed in (("write, np.savez (default)", False), ("write, np.savez_compressed", True)):
            times, path = [], Path(tmp) / f"spikes_{compressed}.npz"
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                spikes.save(path, compressed=compressed)
                times.append(time.perf_counter() - t0)
            rows.append((label, statistics.median(times), path.stat().st_size))
            back = SpikeData.load(path)
            assert (back.times_ms == spikes.times_ms).all() and (back.senders == spikes.senders).all()
    n = len(spikes.times_ms)
    lines = ["# Writing spikes against simulating them", "", machine(), "",
             f"`python benchmarks/bench_write.py --seconds {args.seconds:g} --repeats {args.repeats}`: the paper network, "
             f"Ref 90 Hz, {args.seconds:g} s simulated, {n} spikes; medians of {args.repeats}.", "",
             "| step | ms per simulated s | × simulation | file (bytes per spike) |", "|---|---:|---:|---:|"]
    for label, t, size in rows:
        per_s = 1000.0 * t / args.seconds
        lines.append(f"| {label} | {per_s:.3f} | {t / sim:.2f} | {'' if size is None else f'{size / n:.1f}'} |")
    text = "\n".join(lines) + "\n"
    print(text)
    args.out.write_text(text)


if __name__ == "__main__":
    main()
