"""A killed study resumes: finished chunks are skipped and the result equals an uninterrupted run."""

import os
import signal
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.slow

CMD = [sys.executable, "-m", "scpg", "reproduce", "population-size", "--quick", "--no-progress"]


def run(out, **kw):
    return subprocess.run(CMD + ["--out", str(out)], capture_output=True, text=True, timeout=600, **kw)


def test_kill_9_then_rerun_gives_the_uninterrupted_result(tmp_path):
    killed, clean = tmp_path / "killed", tmp_path / "clean"
    proc = subprocess.Popen(CMD + ["--out", str(killed)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and len(list((killed / "chunks").glob("*.json"))) < 2:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the whole process group: driver, scheduler and workers
    proc.wait()
    n_before = len(list((killed / "chunks").glob("*.json")))
    assert 2 <= n_before < 6, "the kill must land mid-study"
    assert not (killed / "table.csv").exists()
    mtimes = {p.name: p.stat().st_mtime_ns for p in (killed / "chunks").glob("*.json")}

    assert run(killed).returncode == 0
    for p in (killed / "chunks").glob("*.json"):  # finished chunks were not recomputed
        if p.name in mtimes:
            assert p.stat().st_mtime_ns == mtimes[p.name]
    assert run(clean).returncode == 0
    assert (killed / "table.csv").read_text() == (clean / "table.csv").read_text()
    assert (killed / "summary.csv").read_text() == (clean / "summary.csv").read_text()
