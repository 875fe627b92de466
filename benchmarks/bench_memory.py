"""A batch's memory: the peak resident size of a batch of paper networks, against what it must hold.

Each measurement runs in a fresh process (its peak RSS, ``ru_maxrss``, is then the batch's alone): one
network for the process's own floor (the interpreter, numpy, the compiled kernels), then ``--networks``
networks x ``--seconds`` simulated s. It prints, and writes with the machine to benchmarks/results/memory.md,
the batch's peak less the floor, per network, beside what the results must keep (the spikes; the synapses are
drawn again from each seed when read) and the engine's state and chunk buffers (``session_bytes``), min / median
over ``--repeats``.

    python benchmarks/bench_memory.py [--networks 100] [--seconds 10] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

from bench_engine import machine

CHILD = """
import json, resource, sys
if sys.argv[3] == "1":
    import scpg.backends.native.kernels_jit   # numba and the threads' kernels, as a batch's threads load them
from scpg import get_backend, paper_network, paper_protocol
from scpg.backends.native.engine import session_bytes
n, ms = int(sys.argv[1]), float(sys.argv[2])
net = paper_network()
res = get_backend("native").run(net, paper_protocol("paper-steps"), ms, seeds=list(range(1, n + 1)))
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024     # before the synapses are read (drawn again)
kept = sum(r.spikes.times_ms.nbytes + r.spikes.senders.nbytes for r in res)
pairs = sum(c.pre.nbytes + c.post.nbytes for c in res[0].connections)
print(json.dumps({"peak_mb": peak, "kept_mb": kept / 2**20, "pairs_mb": pairs / 2**20,
                  "buffers_mb": session_bytes(net, 1) / 2**20}))
"""


def measure(n: int, seconds: float, with_numba: bool = False) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, str(n), str(seconds * 1000.0), str(int(with_numba))], check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--networks", type=int, default=100)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "memory.md")
    args = ap.parse_args()
    floors, numba_floors, batches = [], [], []
    for _ in range(args.repeats):            # interleaved: all see the same machine
        floors.append(measure(1, args.seconds))
        numba_floors.append(measure(1, args.seconds, with_numba=True))
        batches.append(measure(args.networks, args.seconds))
    floor = [f["peak_mb"] for f in floors]
    numba_floor = [f["peak_mb"] for f in numba_floors]
    peak = [b["peak_mb"] for b in batches]
    kept, buffers = batches[0]["kept_mb"], batches[0]["buffers_mb"]
    per = [(p - statistics.median(floor)) / args.networks for p in peak]
    lines = ["# A batch's memory", "", f"Machine: {machine()}", "",
             f"A batch of {args.networks} paper networks x {args.seconds:g} simulated s (paper-steps) on the native "
             f"engine, each measurement a fresh process; min / median of {args.repeats}.", "",
             "| quantity | min | median |", "|---|---:|---:|",
             f"| one network's process, peak RSS (MB): the floor | {min(floor):.0f} | {statistics.median(floor):.0f} |",
             f"| one network's process with numba imported (a threaded batch's JIT kernels), peak RSS (MB) | "
             f"{min(numba_floor):.0f} | {statistics.median(numba_floor):.0f} |",
             f"| the batch's process, peak RSS (MB) | {min(peak):.0f} | {statistics.median(peak):.0f} |",
             f"| the batch's peak less the floor, per network (MB) | {min(per):.2f} | {statistics.median(per):.2f} |",
             f"| what the results keep: the spikes, per network (MB) | {kept / args.networks:.2f} | |",
             f"| a network's synapse pairs, drawn again from its seed when read, not kept (MB) | "
             f"{batches[0]['pairs_mb']:.2f} | |",
             f"| the engine's state and chunk buffers, per network (MB) | {buffers:.2f} | |", ""]
    text = "\n".join(lines)
    print(text)
    args.out.write_text(text)


if __name__ == "__main__":
    main()
