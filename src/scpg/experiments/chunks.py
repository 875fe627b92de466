"""Long studies as resumable chunks on Dask.

A study is a list of :class:`Job` s. A job is one batch of seeded simulations with one
network, one stimulus and one duration, and the built-in engine runs it in one batched call.
:func:`run_jobs` sends the jobs that have no result yet to a Dask cluster (an
embedded ``LocalCluster`` by default, or the scheduler at ``--scheduler``). It writes
each finished chunk to ``<out>/chunks/<key>.json`` at once (atomically), and
returns the rows of every job in job order.

Rerunning the same command after a kill skips the chunks on disk. Because a
job's rows depend only on its seeds, the result is exactly that of an
uninterrupted run. ``<out>/manifest.json`` holds a fingerprint of the
study: a folder written by a different configuration is refused, never mixed.
"""

from __future__ import annotations

import hashlib
import logging
import json
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

from scpg import __version__
from scpg.errors import ConfigError
from scpg.model.network import FEEDBACK_PAIR, HALF_CENTRE, Network
from scpg.sensors.schedule import Stimulus

#: ``--scheduler`` values that are not addresses: an embedded LocalCluster, or no Dask at all (in-process).
LOCAL, INLINE = "local", "inline"
#: The layout of a chunk's rows; part of every fingerprint, so that chunks of another layout are never read.
ROWS_FORMAT = "rows-3"


@dataclass(frozen=True)
class Job:
    """One chunk: ``seeds`` simulated with the same network, stimulus and duration.

    ``tags`` are copied into every row (e.g. the population size); ``measure`` names a
    function of :data:`MEASURES` that turns one result into one row.
    """

    key: str
    network: Network
    stimulus: Stimulus
    duration_ms: float
    seeds: tuple[int, ...]
    tags: tuple[tuple[str, object], ...] = ()
    backend: str = "native"
    measure: str = "cpg"
    transient_ms: float = 300.0
    options: tuple[tuple[str, object], ...] = field(default=())

    def fingerprint(self) -> str:
        return repr((ROWS_FORMAT, self.key, self.network, self.stimulus.spec, self.stimulus.times_ms, self.stimulus.values,
                     self.stimulus.unit, self.stimulus.mapping, self.duration_ms, self.seeds, self.tags,
                     self.backend, self.measure, self.transient_ms, self.options))


def measure_cpg(result, job: Job) -> dict:
    """CPG_AB frequency, per-population frequency, alternation and rates of one run (after the transient)."""
    from scpg.analysis.summary import _json_safe, population_bursts, startup_ms, summarize

    bursts = population_bursts(result.spikes)
    s = summarize(result, job.transient_ms, bursts=bursts, spectra=False)   # the row reports no spectral measure
    (a, b), (p1, p2) = HALF_CENTRE, FEEDBACK_PAIR
    rhythm = s.rhythm
    row = {"seed": result.seed, "frequency_hz": s.frequency_hz,
           "frequency_a_hz": s.population_frequency_hz.get(a), "frequency_b_hz": s.population_frequency_hz.get(b),
           "alternation": s.alternation,
           "rhythm_healthy": rhythm.healthy if rhythm else None,
           "longest_gap_ms": rhythm.longest_gap_ms if rhythm else None,
           "rate_a_hz": s.rate_hz.get(a), "rate_b_hz": s.rate_hz.get(b),
           "rate_p1_hz": s.rate_hz.get(p1), "rate_p2_hz": s.rate_hz.get(p2),
           "rate_ref_hz": s.rate_hz.get(result.network.sensor_population)}
    if rhythm is not None:
        row["startup_ms"] = startup_ms(bursts[a], bursts[b])
    info = result.info
    for key in ("ring_buffer_saturations", "ring_buffer_shifts"):   # fixed point's provenance, where it has one
        if info is not None and info.get(key) is not None:
            row[key] = info.get(key)
    if s.segments:   # kept whole in the row; tables flatten them into segment{k}_... columns
        row["segments"] = [{"ref_rate_hz": g.ref_rate_hz, "frequency_hz": g.frequency_hz} for g in s.segments]
    return _json_safe(row)


MEASURES: dict[str, Callable] = {"cpg": measure_cpg}


def run_job(job: Job) -> list[dict]:
    """Simulate one chunk and measure every run (runs on a Dask worker)."""
    from scpg.backends.isolated import backend_for

    backend = backend_for(job.backend, **dict(job.options))
    results = backend.run(job.network, job.stimulus, job.duration_ms, list(job.seeds))
    tags = dict(job.tags)
    return [{**tags, "backend": job.backend, **MEASURES[job.measure](r, job)} for r in results]


def study_fingerprint(jobs: Sequence[Job]) -> str:
    h = hashlib.sha256()
    for job in jobs:
        h.update(job.fingerprint().encode())
    return h.hexdigest()[:16]


def chunk_path(out: Path, key: str) -> Path:
    return out / "chunks" / (re.sub(r"[^A-Za-z0-9_.=-]+", "_", key) + ".json")


def write_atomic(path: Path, text: str) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def check_folder(out: Path, name: str, fingerprint: str) -> None:
    """Claim ``out`` for this study, or refuse it if another configuration wrote chunks there.

    A claim with no finished chunk (a run that failed before its first chunk) is taken over.
    """
    out.mkdir(parents=True, exist_ok=True)
    (out / "chunks").mkdir(exist_ok=True)
    manifest = out / "manifest.json"
    if manifest.exists():
        try:
            old = json.loads(manifest.read_text())
        except (ValueError, UnicodeDecodeError):
            old = None
        if old is None and any((out / "chunks").glob("*.json")):
            raise ConfigError(f"{manifest} is unreadable (truncated or not JSON), so the chunks beside it cannot be "
                              "told apart from another study's; allowed: restore it, or a new --out")
        if old is not None and old.get("fingerprint") == fingerprint:
            return
        if old is not None and any((out / "chunks").glob("*.json")):
            raise ConfigError(f"results folder {out} was written by a different configuration "
                              f"({old.get('study')}, fingerprint {old.get('fingerprint')}; this one is "
                              f"{name}, {fingerprint}); allowed: the same configuration, or a new --out")
    write_atomic(manifest, json.dumps({"study": name, "fingerprint": fingerprint, "scpg_version": __version__},
                                       indent=1) + "\n")


class FolderLock:
    """``<out>/.lock`` holding this process's PID while a study writes into ``out``.

    A second run into the same folder is refused with one line; a lock left by a dead process
    (killed, crashed) is taken over.
    """

    def __init__(self, out: Path):
        self.path = Path(out) / ".lock"
        self.mine = False

    def __enter__(self) -> "FolderLock":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                pid = _read_pid(self.path)
                if pid is not None and pid != os.getpid() and _alive(pid):
                    raise ConfigError(f"results folder {self.path.parent} is in use by process {pid} (its "
                                      f"{self.path.name}); allowed: wait for it, or another --out") from None
                if pid == os.getpid():
                    return self  # re-entered by the same process (nested study): the outer holds it
                self.path.unlink(missing_ok=True)  # stale: its process is gone
                continue
            with os.fdopen(fd, "w") as fh:
                fh.write(f"{os.getpid()}\n")
            self.mine = True
            return self
        raise ConfigError(f"results folder {self.path.parent}: could not take {self.path.name}")

    def __exit__(self, *exc) -> None:
        if self.mine:
            self.path.unlink(missing_ok=True)


def _read_pid(path: Path) -> int | None:
    try:
        return int(path.read_text().strip())
    except (OSError, ValueError):
        return None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def read_chunk(path: Path):
    """A finished chunk's result, or ``None`` when the file is empty or corrupt (it is then recomputed)."""
    try:
        return json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError):
        return None


def check_scheduler(scheduler: str) -> str:
    """``scheduler`` if it is ``local``, ``inline`` or looks like a scheduler address, else a one-line error."""
    if scheduler not in (LOCAL, INLINE) and not re.fullmatch(r"(tcp|tls|inproc|ucx)://\S+|[\w.-]+:\d+", scheduler):
        raise ConfigError(f"scheduler = {scheduler!r} is not allowed; allowed: 'local' (embedded cluster), "
                          "'inline' (no Dask), or a scheduler address such as tcp://10.0.0.5:8786")
    return scheduler


def connect(scheduler: str, n_workers: int | None = None):
    """A Dask client: ``local`` starts an embedded LocalCluster, anything else is a scheduler address."""
    from dask.distributed import Client, LocalCluster

    check_scheduler(scheduler)
    if scheduler == LOCAL:
        n = n_workers or min(2, os.cpu_count() or 1)
        # One numba thread per worker: the workers are the parallelism.
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               env={"NUMBA_NUM_THREADS": "1"}, silence_logs=logging.ERROR)
        return Client(cluster)
    try:
        client = Client(scheduler, timeout="5s")
    except (OSError, TimeoutError) as err:
        raise ConfigError(f"scheduler = {scheduler!r} is unreachable ({type(err).__name__}: {err}); allowed: "
                          "'local' (embedded cluster), 'inline' (no Dask), or the address of a running "
                          "dask scheduler, e.g. tcp://10.0.0.5:8786") from None
    if not client.scheduler_info().get("workers"):
        wait = worker_timeout_s()
        print(f"scpg: scheduler {scheduler} has no workers; waiting up to {wait:g} s for one "
              "(SCPG_WORKER_TIMEOUT_S)", file=sys.stderr, flush=True)
        try:
            client.wait_for_workers(1, timeout=wait)
        except TimeoutError:
            client.close()
            raise ConfigError(f"scheduler = {scheduler!r} has no workers after {wait:g} s; allowed: a scheduler "
                              "with workers (start one: dask worker " + scheduler + "), or a longer "
                              "SCPG_WORKER_TIMEOUT_S") from None
    return client


def worker_timeout_s() -> float:
    """How long to wait for a worker on a scheduler that has none: ``SCPG_WORKER_TIMEOUT_S``, default 60 s."""
    from scpg.errors import check_number

    return check_number("SCPG_WORKER_TIMEOUT_S", os.environ.get("SCPG_WORKER_TIMEOUT_S", "60"), low=0.0, high=1e6)


def close(client, scheduler: str) -> None:
    """Close a client made by :func:`connect` (and its embedded cluster)."""
    cluster = client.cluster
    client.close()
    if cluster is not None and scheduler == LOCAL:
        cluster.close()


def run_chunks(name: str, fingerprint: str, tasks: Sequence[tuple[str, Callable, object]], out: str | Path,
               scheduler: str = LOCAL, n_workers: int | None = None, progress: bool = True,
               client=None) -> list:
    """Run every ``(key, fn, arg)`` whose chunk file is missing; write ``fn(arg)`` (JSON) as each finishes.

    Returns the results of all tasks, in task order, read back from the chunk files. ``client``:
    an open Dask client to reuse across calls (it is left open); otherwise one is made from
    ``scheduler`` and closed at the end.
    """
    out = Path(out)
    keys = [key for key, _, _ in tasks]
    if len(set(keys)) != len(keys):
        raise ValueError("task keys must be unique")
    with FolderLock(out):
        check_folder(out, name, fingerprint)
        pending = []
        for t in tasks:
            path = chunk_path(out, t[0])
            if path.exists() and read_chunk(path) is None:
                print(f"scpg: chunk {path} is empty or corrupt; it is computed again", file=sys.stderr)
                path.unlink()
            if not path.exists():
                pending.append(t)
        if pending:
            _run_pending(name, fingerprint, tasks, pending, out, scheduler, n_workers, progress, client)
        return [read_chunk(chunk_path(out, key)) for key in keys]


def _run_pending(name, fingerprint, tasks, pending, out, scheduler, n_workers, progress, client) -> None:
    from tqdm import tqdm

    bar = tqdm(total=len(tasks), initial=len(tasks) - len(pending), desc=name, unit="chunk",
               disable=not progress, leave=False)

    def done(key: str, result) -> None:
        write_atomic(chunk_path(out, key), json.dumps(result) + "\n")
        bar.update(1)

    try:
        if scheduler == INLINE:
            for key, fn, arg in pending:
                done(key, fn(arg))
            return
        from dask.distributed import as_completed

        own = client is None
        client = connect(scheduler, n_workers) if own else client
        quiet = _QuietDistributed()
        try:
            futures = {client.submit(fn, arg, key=f"{name}-{fingerprint}-{key}", pure=False): key
                       for key, fn, arg in pending}
            quiet.on()
            try:
                for fut in as_completed(futures):
                    done(futures[fut], fut.result())
            except (OSError, TimeoutError) as err:
                raise _lost(out, err) from None
            except Exception as err:  # a cancelled future: the scheduler or its workers went away
                if type(err).__name__ in ("CancelledError", "FutureCancelledError", "CommClosedError"):
                    raise _lost(out, err) from None
                raise
            quiet.restore()
        finally:
            if own:
                close(client, scheduler)
    finally:
        bar.close()


class _QuietDistributed:
    """While this process waits on a cluster, the client's reconnection messages and tracebacks
    (logged by ``distributed``, ``asyncio`` and ``tornado``) would only repeat what the one-line
    error says when the cluster goes away: they are silenced, and the levels restored after a run."""

    NAMES = ("distributed", "asyncio", "tornado")

    def __init__(self):
        self.levels = None

    def on(self) -> None:
        names = [n for n in list(logging.root.manager.loggerDict)
                 if any(n == p or n.startswith(p + ".") for p in self.NAMES)] + list(self.NAMES)
        if self.levels is None:
            self.levels = {n: logging.getLogger(n).level for n in names}
        for name in names:
            logging.getLogger(name).setLevel(logging.CRITICAL + 1)

    def restore(self) -> None:
        for name, level in (self.levels or {}).items():
            logging.getLogger(name).setLevel(level)


def _lost(out: Path, err: BaseException) -> ConfigError:
    n = len(list((out / "chunks").glob("*.json")))
    return ConfigError(f"the Dask cluster went away ({type(err).__name__}); nothing finished is lost: {n} chunks "
                       f"are on disk in {out}/chunks; allowed: rerun the same command to resume")


def run_jobs(name: str, jobs: Sequence[Job], out: str | Path, scheduler: str = LOCAL,
             n_workers: int | None = None, progress: bool = True) -> list[dict]:
    """Run every job that has no chunk file yet; return all rows in job order."""
    chunks = run_chunks(name, study_fingerprint(jobs), [(j.key, run_job, j) for j in jobs], out, scheduler,
                        n_workers, progress)
    return [row for rows in chunks for row in rows]
