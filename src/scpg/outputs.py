"""Nothing lost: results replaced whole, one writer per folder, room checked before writing.

* :func:`staged` gives a command a temporary folder beside its result; the files written there
  replace the earlier ones only when all are written, all or none (a failure while they move in
  puts the earlier ones back). On any failure the temporary folder is removed, the earlier result
  stays, and an ``OSError`` becomes one :class:`ConfigError` naming the path and the cause (disk
  full, file too large, permission).
* :class:`FolderLock` (``<folder>/.lock``) refuses a second writer with one line naming the
  first. It rests on the kernel's ``flock`` of the open file: the kernel releases it when its
  process ends, however it ends, so there is no staleness to judge and no takeover race; whatever
  a leftover ``.lock`` file holds (a PID, garbage, nothing) is no writer.
* :func:`check_room` refuses, before writing, what the disk or the file-size limit
  (``RLIMIT_FSIZE``) cannot take.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable, Iterator

from scpg.errors import ConfigError

#: Prefix of a staging folder (``<folder>/.partial-<pid>-<random>``).
STAGING_PREFIX = ".partial-"

_CAUSES = {errno.ENOSPC: "the disk is full", errno.EFBIG: "a file would exceed the file-size limit",
           errno.EACCES: "permission denied", errno.EPERM: "permission denied", errno.EROFS: "read-only file system",
           errno.EDQUOT: "the disk quota is exceeded"}


def describe(err: OSError) -> str:
    """One line for an ``OSError``: the cause in words and the file."""
    cause = _CAUSES.get(err.errno or 0, err.strerror or type(err).__name__)
    return f"{cause}: {err.filename}" if err.filename else cause


def write_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file beside it: the file is the old one or the new one."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _remove_stale_staging(folder: Path) -> None:
    """Staging folders left by killed processes (their PID no longer runs) are removed."""
    for p in folder.glob(STAGING_PREFIX + "*"):
        pid = p.name[len(STAGING_PREFIX):].split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and process_start(int(pid)) is None:
            shutil.rmtree(p, ignore_errors=True)


@contextmanager
def staged(folder: str | Path, replaces: Iterable[str] = ()) -> Iterator[Path]:
    """A temporary folder whose files replace those of ``folder`` when the block succeeds.

    ``replaces``: names of the earlier result that the new one does not write are removed then, so
    that what is left is this result's (e.g. an earlier run's raster after a ``--no-plot`` run).
    """
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        _remove_stale_staging(folder)
        tmp = Path(tempfile.mkdtemp(prefix=f"{STAGING_PREFIX}{os.getpid()}-", dir=folder))
    except OSError as err:
        raise ConfigError(f"cannot write into {folder} ({describe(err)})") from None
    try:
        yield tmp
        names = [p.name for p in tmp.iterdir()]
        _swap_in(tmp, folder, names, sorted(set(replaces) - set(names)))
    except OSError as err:
        raise ConfigError(f"cannot write the result into {folder} ({describe(err)}); the earlier result there "
                          "is kept") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _swap_in(tmp: Path, folder: Path, names: list[str], stale: list[str]) -> None:
    """Move ``names`` from ``tmp`` into ``folder`` and the earlier result's ``stale`` files out, all or none: each
    earlier file is moved aside before its new one goes in, and on any failure every new file is taken out and
    every earlier one put back, so that the folder holds the earlier result whole. A folder standing where a
    file goes is refused before anything moves (it may hold a user's files)."""
    for name in names:
        target = folder / name
        if target.is_dir() and not target.is_symlink():
            raise IsADirectoryError(errno.EISDIR, "a folder stands where a file of the result goes", str(target))
    aside = Path(tempfile.mkdtemp(prefix=f"{STAGING_PREFIX}{os.getpid()}-old-", dir=folder))
    moved: list[tuple[str, bool, bool]] = []       # (name, the earlier file moved aside, a new file put in)
    try:
        for name in [*names, *stale]:
            target, new = folder / name, name in names
            had = os.path.lexists(target)
            if had:
                os.replace(target, aside / name)
            moved.append((name, had, False))
            if new:
                os.replace(tmp / name, target)
                moved[-1] = (name, had, True)
    except OSError:
        for name, had, placed in reversed(moved):
            try:
                if placed:
                    (folder / name).unlink(missing_ok=True)
                if had:
                    os.replace(aside / name, folder / name)
            except OSError:                        # pragma: no cover - best effort: the disk failed twice
                pass
        raise
    finally:
        shutil.rmtree(aside, ignore_errors=True)


@contextmanager
def staged_file(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` (same suffix) that replaces it when the block succeeds."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.partial-{os.getpid()}{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as err:
        raise ConfigError(f"cannot write {path} ({describe(err)}); the earlier file there is kept") from None
    finally:
        tmp.unlink(missing_ok=True)


def check_room(folder: str | Path, need_bytes: float, largest_file_bytes: float | None = None) -> None:
    """Refuse, before writing, ``need_bytes`` that the disk under ``folder`` cannot take, or a file of
    ``largest_file_bytes`` beyond the process's file-size limit."""
    folder = Path(folder)
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        return
    if need_bytes > free:
        raise ConfigError(f"{folder}: the result needs about {need_bytes / 2**20:.3g} MiB and the disk has "
                          f"{free / 2**20:.3g} MiB free; allowed: a folder on a disk with room")
    try:
        import resource

        limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    except (ImportError, ValueError, OSError):  # pragma: no cover - not on POSIX
        return
    biggest = need_bytes if largest_file_bytes is None else largest_file_bytes
    if limit != resource.RLIM_INFINITY and biggest > limit:
        raise ConfigError(f"{folder}: a file of the result needs about {biggest / 2**20:.3g} MiB and the file-size "
                          f"limit (ulimit -f) is {limit / 2**20:.3g} MiB; allowed: a larger limit")


def process_start(pid: int) -> str | None:
    """A token for when process ``pid`` started (Linux: /proc start time), "" where that is unknown but the
    process runs, and None when no such process runs."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            stat = fh.read().decode(errors="replace")
        return stat.rsplit(")", 1)[1].split()[19]       # field 22, starttime, after the command's ")"
    except FileNotFoundError:
        return None
    except (OSError, IndexError):
        pass
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return None
    except PermissionError:
        return ""
    return ""


@contextmanager
def stdout_to_stderr() -> Iterator[None]:
    """Everything written to standard output inside the block, by Python or by a library's C code (NEURON,
    sPyNNaker), goes to standard error: stdout stays the contract of ``--json``, one JSON document."""
    import sys

    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:                       # no stdout to guard
        yield
        return
    try:
        os.dup2(2, 1)
        from contextlib import redirect_stdout

        with redirect_stdout(sys.stderr):
            yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def file_lock(path: str | Path) -> "FolderLock":
    """The lock of one result file: ``.<name>.lock`` beside it, so that writing one file never locks (nor is
    blocked by another user's lock of) its whole folder, e.g. ``/tmp``."""
    path = Path(path)
    lock = FolderLock(path.parent, "result file", f".{path.name}.lock")
    lock.subject = path
    return lock


class FolderLock:
    """``<folder>/.lock``, held with the kernel's ``flock`` while this process writes into ``folder``.

    A second writer (another process holding the lock) is refused with one line naming it (the PID the
    holder wrote into the file, for the reader). The kernel drops the lock when its holder exits or is
    killed, so a leftover file is simply taken. The file is removed on release, under the lock; a waiter
    that opened it before then sees that the path no longer names the file it locked, and tries again.
    Re-entered by the same process (a nested study), the outer lock holds.
    """

    _held: set[str] = set()        # lock files this process holds (re-entrance)

    def __init__(self, folder: str | Path, what: str = "results folder", name: str = ".lock"):
        self.path = Path(folder) / name
        self.what = what
        self.subject = Path(folder)
        self.mine = False
        self._fd: int | None = None

    def _holder(self) -> str:
        """Who holds it, as the holder wrote it (best effort: a holder may write nothing readable)."""
        try:
            text = self.path.read_bytes()[:200].decode("utf-8", "replace").strip()
            holder = json.loads(text) if text.startswith("{") else {"pid": int(text)}
            return f"process {int(holder['pid'])}"
        except (OSError, ValueError, KeyError, TypeError):
            return "another process"

    def __enter__(self) -> "FolderLock":

        key = str(self.path.resolve())
        if key in FolderLock._held:
            return self
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise ConfigError(f"cannot write into {self.path.parent} ({describe(err)})") from None
        for _ in range(100):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as err:               # e.g. another user's lock file, or a read-only folder
                raise ConfigError(f"cannot take {self.path} ({describe(err)}); allowed: a folder this user can "
                                  "write, or another --out") from None
            try:
                taken = self._take(fd)
            except BaseException as exc:
                if not isinstance(exc, ConfigError):   # Ctrl-C or SIGTERM while taking it: leave no file behind
                    self._abandon(fd)
                os.close(fd)
                raise
            if not taken:                         # released and removed by its holder meanwhile: try again
                os.close(fd)
                continue
            self._fd, self.mine = fd, True
            FolderLock._held.add(key)
            return self
        raise ConfigError(f"{self.what} {self.subject}: could not take {self.path.name}")

    def _take(self, fd: int) -> bool:
        """Lock the open file ``fd`` and write our PID; False if the path no longer names it (try again)."""
        import fcntl

        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigError(f"{self.what} {self.subject} is in use by {self._holder()} (its "
                              f"{self.path.name}); allowed: wait for it, or another --out") from None
        except OSError as err:
            raise ConfigError(f"cannot take {self.path} ({describe(err)})") from None
        try:
            same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            try:                                  # the PID is for the message only: the kernel's lock is the lock
                os.ftruncate(fd, 0)
                os.write(fd, (json.dumps({"pid": os.getpid()}) + "\n").encode())
            except OSError:                       # a full disk: the command's own room check names the path
                pass
        return same

    def _abandon(self, fd: int) -> None:
        """Interrupted while taking the lock: remove the file if we hold it (under the lock, as on release)."""
        import fcntl

        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)        # ours already, or free: then ours
            if os.fstat(fd).st_ino == os.stat(self.path).st_ino:
                self.path.unlink(missing_ok=True)
        except OSError:                           # held by another process, or gone: leave it
            pass

    def __exit__(self, *exc) -> None:
        if self.mine:
            FolderLock._held.discard(str(self.path.resolve()))
            self.path.unlink(missing_ok=True)      # under the lock: a waiter then finds another file, or none
            if self._fd is not None:
                os.close(self._fd)
            self.mine, self._fd = False, None
