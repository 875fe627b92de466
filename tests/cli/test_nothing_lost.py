"""Nothing lost: a failing write leaves the earlier result whole, one writer per folder, a clean stop.

Each command runs in a fresh process (``python -m scpg``), as a user runs it, under a file-size
limit (``RLIMIT_FSIZE``) or on a small tmpfs disk that fills up; afterwards the earlier result's
files are byte for byte what they were, no staging folder is left, and the error is one line.
No test here waits a fixed time: a process is signalled once its lock file exists.
"""

from __future__ import annotations

import errno
import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from tests.waiting import wait_until

QUICK = ["--quick", "--scheduler", "inline", "--no-progress"]
#: Commands that write a folder (``--out`` is appended) and a small, fast form of each.
COMMANDS = {
    "run": ["run", "--duration-ms", "2000", "--no-plot"],
    "export": ["export"],
    "reproduce": ["reproduce", "steps", *QUICK],
    "robot": ["robot", "--duration-s", "1", "--no-video", "--json"],   # --json: no progress bar
    "robot-adapt": ["robot-adapt", "--values", "0", "--seeds", "1", "--duration-s", "1", "--no-progress"],
}
NEEDS_MUJOCO = {"robot", "robot-adapt"}


def scpg(argv, fsize: int | None = None, env=None, **kw) -> subprocess.CompletedProcess:
    def limit():
        if fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    return subprocess.run([sys.executable, "-m", "scpg", *argv], capture_output=True, text=True, preexec_fn=limit,
                          env={**os.environ, "MPLBACKEND": "Agg", **(env or {})}, timeout=600, **kw)


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every result file under ``folder`` (the study chunks and locks aside) and its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and "chunks" not in p.parts and p.name != "manifest.json"}


def out_args(name: str, out: Path) -> list[str]:
    return ["--out", str(out / "cpg.nir")] if name == "export" else ["--out", str(out)]


def skip_without_mujoco(name: str) -> None:
    if name in NEEDS_MUJOCO:
        pytest.importorskip("mujoco")


@pytest.mark.slow
@pytest.mark.parametrize("name", list(COMMANDS))
def test_a_file_size_limit_keeps_the_earlier_result(name, tmp_path):
    skip_without_mujoco(name)
    out = tmp_path / "out"
    first = scpg(COMMANDS[name] + out_args(name, out))
    assert first.returncode == 0, first.stderr
    before = snapshot(out)
    assert before
    again = scpg(COMMANDS[name] + out_args(name, out), fsize=4096)    # 4 KiB: every result has a larger file
    assert again.returncode in (1, 2), again.stderr
    err = again.stderr.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in again.stderr, again.stderr
    assert "file-size limit" in err[0], err[0]
    assert snapshot(out) == before                        # the earlier result, byte for byte
    assert not list(out.rglob(".partial-*")) and not list(out.rglob("*.tmp"))


@pytest.fixture
def small_disk(tmp_path):
    """A 16 MiB tmpfs mounted for the test (skipped where this user may not mount)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=16m", "tmpfs", str(disk)], capture_output=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({mounted.stderr.decode().strip() or 'not allowed'})")
    yield disk
    subprocess.run(["umount", "-l", str(disk)], capture_output=True)


def fill(disk: Path, leave_bytes: int) -> None:
    """Fill ``disk`` up to ``leave_bytes`` of free space."""
    import shutil

    free = shutil.disk_usage(disk).free
    with open(disk / "filler", "wb") as fh:
        fh.write(b"\0" * max(0, free - leave_bytes))


@pytest.mark.slow
@pytest.mark.parametrize("name", list(COMMANDS))
def test_a_full_disk_keeps_the_earlier_result(name, small_disk):
    skip_without_mujoco(name)
    out = small_disk / "out"
    first = scpg(COMMANDS[name] + out_args(name, out))
    assert first.returncode == 0, first.stderr
    before = snapshot(out)
    fill(small_disk, 8192)
    again = scpg(COMMANDS[name] + out_args(name, out))
    err = again.stderr.strip().splitlines()
    assert again.returncode in (1, 2) and len(err) == 1 and "Traceback" not in again.stderr, again.stderr
    assert "disk" in err[0], err[0]
    assert snapshot(out) == before
    assert not list(out.rglob(".partial-*"))


def test_a_second_writer_is_refused_and_a_leftover_lock_file_is_not_a_writer(tmp_path, capsys):
    """Locks rest on the kernel's flock: a holder is refused in one line; a .lock file that no process holds
    (a live PID written into it, binary garbage, nothing, an earlier version's PID) is simply taken."""
    from scpg.cli import main
    from scpg.outputs import FolderLock

    out = tmp_path / "o"
    holder = subprocess.Popen([sys.executable, "-c", "import sys; from scpg.outputs import FolderLock\n"
                               f"with FolderLock({str(out)!r}):\n    print('held', flush=True); sys.stdin.read()"],
                              stdout=subprocess.PIPE, stdin=subprocess.PIPE, text=True)   # holds until killed
    try:
        assert holder.stdout.readline().strip() == "held"
        assert main(["run", "--duration-ms", "500", "--no-plot", "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"in use by process {holder.pid}" in err[0], err
        for text in (f'{{"pid": {holder.pid}}}\n'.encode(), b"\xff\xfe\x00garbage\x80", b"", f"{holder.pid}".encode()):
            other = tmp_path / f"p{len(text)}"
            other.mkdir()
            (other / ".lock").write_bytes(text)          # a live PID, but no process holds the lock
            assert main(["run", "--duration-ms", "200", "--no-plot", "--out", str(other)]) == 0, text
            assert not (other / ".lock").exists()
    finally:
        holder.kill()
        holder.wait()
    with FolderLock(out):      # and a lock is free again once its holder is gone
        pass
    assert not (out / ".lock").exists()


def test_a_lock_file_this_user_cannot_open_is_one_line(tmp_path, capsys):
    import os

    from scpg.cli import main

    if os.geteuid() == 0:
        pytest.skip("root opens any file")
    out = tmp_path / "o"
    out.mkdir()
    (out / ".lock").write_text("")
    (out / ".lock").chmod(0o000)
    assert main(["run", "--duration-ms", "200", "--no-plot", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot take" in err[0] and ".lock" in err[0]


def test_the_lock_is_the_kernels(tmp_path):
    """Another open file description of the same .lock cannot flock it while a FolderLock holds it."""
    import fcntl
    import os

    from scpg.outputs import FolderLock

    with FolderLock(tmp_path):
        fd = os.open(tmp_path / ".lock", os.O_RDWR)
        try:
            with pytest.raises(BlockingIOError):
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        finally:
            os.close(fd)


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_ctrl_c_and_sigterm_stop_with_one_line(sig, code, tmp_path):
    """A long study is stopped once it holds its folder: one line, the exit status, its finished chunks kept."""
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "scpg", "reproduce", "population-size", "--scheduler", "inline",
                             "--no-progress", "--out", str(out)], stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "MPLBACKEND": "Agg"})
    try:
        wait_until(lambda: (out / ".lock").exists() or proc.poll() is not None, 300, "the study's lock")
        assert proc.poll() is None, proc.stderr.read()
        proc.send_signal(sig)
        err = proc.communicate(timeout=300)[1]
    finally:
        proc.kill()
    assert proc.returncode == code, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("scpg: interrupted; finished work kept in") and "rerun to resume" in lines[0]
    assert not (out / ".lock").exists() and not list(out.glob(".partial-*"))


def test_a_chunk_of_the_wrong_shape_is_computed_again(tmp_path, capsys):
    from scpg.cli import main

    out = tmp_path / "x"
    assert main(["reproduce", "steps", *QUICK, "--out", str(out)]) == 0
    table = (out / "table.csv").read_text()
    chunk = sorted((out / "chunks").glob("*.json"))[0]
    chunk.write_text('{"not": "rows"}\n')
    capsys.readouterr()
    assert main(["reproduce", "steps", *QUICK, "--out", str(out)]) == 0
    assert f"chunk {chunk} has the wrong shape; it is computed again" in capsys.readouterr().err
    assert (out / "table.csv").read_text() == table


@pytest.mark.slow
@pytest.mark.parametrize("name, module", [("run", "scpg.experiments.run"), ("export", "scpg.outputs"),
                                          ("robot", "scpg.robot.simulation.report")])
def test_a_write_that_fails_half_way_keeps_the_earlier_result(name, module, tmp_path, monkeypatch, capsys):
    """With the room check out of the way, the write itself fails (file-size limit, in this process):
    the staging folder is dropped, the earlier files stay, and the error is one line."""
    import importlib

    from scpg.cli import main

    skip_without_mujoco(name)
    out = tmp_path / "out"
    assert main(COMMANDS[name] + out_args(name, out)) == 0
    before = snapshot(out)
    monkeypatch.setattr(importlib.import_module(module), "check_room", lambda *a, **k: None)
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    capsys.readouterr()
    resource.setrlimit(resource.RLIMIT_FSIZE, (8192, hard))
    try:
        code = main(COMMANDS[name] + out_args(name, out))
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
    err = capsys.readouterr().err.strip().splitlines()
    assert code in (1, 2) and len(err) == 1, err
    assert "file-size limit" in err[0] and "is kept" in err[0], err[0]
    assert snapshot(out) == before
    assert not list(out.rglob(".partial-*"))


@pytest.mark.parametrize("fails_at", [1, 3])
def test_a_result_that_fails_while_moving_in_puts_the_earlier_one_back(fails_at, tmp_path, monkeypatch, capsys):
    """The new files move in one by one: if the n-th move fails (a file made immutable, say), those already in are
    taken out and the earlier ones put back, so the folder holds the earlier result whole, as the error says."""
    import scpg.outputs
    from scpg.cli import main

    out = tmp_path / "out"
    assert main(["run", "--duration-ms", "1000", "--no-plot", "--out", str(out)]) == 0
    before = snapshot(out)
    real, calls = os.replace, []

    def failing(src, dst):
        if ".partial-" in str(src) and "-old-" not in str(src) and "-old-" not in str(dst):   # a new file going in
            calls.append(dst)
            if len(calls) == fails_at:
                raise PermissionError(errno.EPERM, "Operation not permitted", str(dst))
        return real(src, dst)

    monkeypatch.setattr(scpg.outputs.os, "replace", failing)
    capsys.readouterr()
    assert main(["run", "--duration-ms", "500", "--seed", "5", "--no-plot", "--out", str(out)]) == 2
    assert "is kept" in capsys.readouterr().err and len(calls) == fails_at
    assert snapshot(out) == before and not list(out.glob(".partial-*"))


def test_a_folder_where_a_file_of_the_result_goes_is_refused_before_anything_moves(tmp_path, capsys):
    from scpg.cli import main

    out = tmp_path / "out"
    assert main(["run", "--duration-ms", "1000", "--no-plot", "--out", str(out)]) == 0
    (out / "frequency.csv").unlink()
    (out / "frequency.csv").mkdir()
    (out / "frequency.csv" / "mine.txt").write_text("a user's file")
    before = snapshot(out)
    capsys.readouterr()
    assert main(["run", "--duration-ms", "500", "--seed", "5", "--no-plot", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "a folder stands where a file of the result goes" in err and "is kept" in err
    assert snapshot(out) == before


def test_a_command_that_writes_one_file_locks_that_file_not_its_folder(tmp_path, capsys):
    """``export --out DIR/x.nir`` takes ``DIR/.x.nir.lock``: a holder of the folder's lock (another user's
    study in a shared /tmp, say) blocks nothing, a holder of that file's lock blocks that file only."""
    pytest.importorskip("nir")
    from scpg.cli import main
    from scpg.outputs import FolderLock, file_lock

    target = tmp_path / "x.nir"

    def holding(lock: str) -> subprocess.Popen:
        proc = subprocess.Popen([sys.executable, "-c", "import sys; from scpg.outputs import FolderLock, file_lock\n"
                                 f"with {lock}:\n    print('held', flush=True); sys.stdin.read()"],
                                stdout=subprocess.PIPE, stdin=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "held"
        return proc

    folder = holding(f"FolderLock({str(tmp_path)!r})")        # the whole folder held: a file in it is free
    try:
        assert main(["export", "--out", str(target)]) == 0
    finally:
        folder.kill()
        folder.wait()
    capsys.readouterr()
    one = holding(f"file_lock({str(target)!r})")
    try:
        assert main(["export", "--out", str(target)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"result file {target} is in use by process {one.pid}" in err[0], err
        assert main(["export", "--out", str(tmp_path / "y.nir")]) == 0      # another file of the folder: free
    finally:
        one.kill()
        one.wait()
    assert {"x.nir", "y.nir"} <= {p.name for p in tmp_path.iterdir()}
    with file_lock(target), FolderLock(tmp_path):             # both free again once their holders are gone
        pass


def test_an_interrupt_while_taking_the_lock_leaves_no_lock_file(tmp_path, monkeypatch):
    """Ctrl-C between creating ``.lock`` and holding it (the moment a user who sees the file may press it):
    the file goes with the interrupted command, as it does on release; a lock another process holds stays."""
    from scpg import outputs
    from scpg.outputs import FolderLock

    def interrupted(fd, length):
        raise KeyboardInterrupt

    monkeypatch.setattr(outputs.os, "ftruncate", interrupted)
    with pytest.raises(KeyboardInterrupt):
        with FolderLock(tmp_path):
            pass
    assert not (tmp_path / ".lock").exists()
    monkeypatch.undo()
    holder = subprocess.Popen([sys.executable, "-c", "import sys; from scpg.outputs import FolderLock\n"
                               f"with FolderLock({str(tmp_path)!r}):\n    print('held', flush=True); sys.stdin.read()"],
                              stdout=subprocess.PIPE, stdin=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        lock = FolderLock(tmp_path)
        fd = os.open(lock.path, os.O_RDWR)
        lock._abandon(fd)                      # interrupted beside a holder: its file is not ours to remove
        os.close(fd)
        assert (tmp_path / ".lock").exists()
    finally:
        holder.communicate("", timeout=60)
    assert not (tmp_path / ".lock").exists()   # the holder removed it on release
