"""numba for the whole package: whether it is here, and the compiled functions a run calls.

numba is a pinned dependency; without it the built-in engine falls back to its numpy kernel and
the fixed-point engines are unavailable. ``HAVE_NUMBA`` is decided without importing numba, and
``scpg.jit.numba`` imports it on first access (half a second, its cache loads included).

:func:`compiled` is how the run path gets a compiled function: the ahead-of-time build of it
(:mod:`scpg.aot`, made by ``make``), which loads without numba, when that build is present and
was made from the current source; else the JIT-compiled one from its module (numba imported).
``SCPG_AOT=0`` always takes the JIT one. pycc's functions do not check their arguments (a wrong
dtype or a strided view reads wrong memory), so :class:`AheadOfTime` checks each call against its
signatures and calls the JIT for anything else.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import json
import os
import sys
from itertools import compress
from operator import is_not
from pathlib import Path

import numpy as np

HAVE_NUMBA = importlib.util.find_spec("numba") is not None

_resolved: dict[tuple, object] = {}


def __getattr__(name: str):
    if name == "numba":   # imported on first use, not with scpg.jit
        if not HAVE_NUMBA:  # pragma: no cover - exercised only where numba is absent
            return None
        import numba

        globals()["numba"] = numba
        return numba
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def compiled(module: str, name: str):
    """The compiled function ``module.name``: its ahead-of-time build where fresh, else numba's JIT.

    Resolved once per process (``SCPG_AOT`` and ``SCPG_AOT_DIR`` are read then; :func:`reset` forgets):
    a closed loop calls it every control step.
    """
    try:
        return _resolved[(module, name)]
    except KeyError:
        pass
    fn = None if os.environ.get("SCPG_AOT") == "0" else _ahead_of_time(module, name)
    if fn is None:
        fn = getattr(importlib.import_module(module), name)
    _resolved[(module, name)] = fn
    return fn


def thread_count() -> int:
    """numba's thread count: asked of numba once it is imported; before, ``NUMBA_NUM_THREADS`` where set
    (a study's workers set it to 1 and never import numba); else numba is imported to ask."""
    if "numba" in globals() or not os.environ.get("NUMBA_NUM_THREADS", "").strip().isdigit():
        return __getattr__("numba").get_num_threads() if HAVE_NUMBA else 1
    return max(1, int(os.environ["NUMBA_NUM_THREADS"]))


def reset() -> None:
    """Forget every resolved function and loaded build (after changing ``SCPG_AOT`` or ``SCPG_AOT_DIR``)."""
    _resolved.clear()
    _loaded.clear()


def using_ahead_of_time(module: str, name: str) -> bool:
    """Whether :func:`compiled` gives the ahead-of-time build of ``module.name``."""
    return isinstance(compiled(module, name), AheadOfTime)


#: The ahead-of-time build: ``_aot.<tag>.so`` and its record ``_aot.json``.
MODULE = "_aot"
#: The robot's build beside it, ``_aot_robot.<tag>.so``: its functions call MuJoCo's C library, whose symbols are made
#: global (:func:`_load_mujoco_globally`) before it loads, so that a network run never loads MuJoCo.
ROBOT_MODULE = "_aot_robot"
PACKAGE_DIR = Path(__file__).resolve().parent
#: Where a build is looked for: ``SCPG_AOT_DIR`` (a folder holding ``_aot*.so`` and ``_aot.json``), else the package.
DIR_VARIABLE = "SCPG_AOT_DIR"


class AheadOfTime:
    """One exported function: its pycc builds, one per signature, called only with arguments that match.

    A signature is a tuple per argument: ``("array", dtype, ndim, layout)`` (layout ``C``: C-contiguous;
    ``A``: any strides; aligned either way) or ``("int",)`` / ``("float",)``. Anything else goes to the
    JIT function (imported then). An array already checked at a position is not checked again while it is
    the same object (a session passes its synapse arrays, the same objects, on every step), and the build
    that matched last is tried first: about 2 us a call, numba's own dispatch about 5.
    """

    def __init__(self, module: str, name: str, builds: list[tuple[tuple, object]]):
        self.module, self.name = module, name
        self.builds = builds
        self._checks = [_Check(signature) for signature, _ in builds]
        self._order = list(range(len(builds)))
        self._jit = None

    def __call__(self, *args):
        for k in self._order:
            if self._checks[k].accepts(args):
                if k != self._order[0]:
                    self._order.remove(k)
                    self._order.insert(0, k)
                return self.builds[k][1](*args)
        if self._jit is None:
            import importlib

            self._jit = getattr(importlib.import_module(self.module), self.name)
        return self._jit(*args)

    def __repr__(self) -> str:
        return f"<ahead-of-time {self.module}.{self.name}: {len(self.builds)} signatures>"


class _Check:
    """One signature's argument check. It remembers the last arguments it accepted: on the next call only
    the positions holding other objects are checked (found in C: ``compress`` over ``is_not``)."""

    def __init__(self, signature: tuple):
        self.n = len(signature)
        self.specs = tuple((spec[0], np.dtype(spec[1]), spec[2], spec[3] == "C") if spec[0] == "array" else (spec[0],)
                           for spec in signature)     # a dtype compares with a dtype at half the cost of a name
        self.everything = range(self.n)
        self.last: tuple | None = None

    def accepts(self, args: tuple) -> bool:
        if len(args) != self.n:
            return False
        last = self.last
        positions = self.everything if last is None else compress(self.everything, map(is_not, args, last))
        specs = self.specs
        for i in positions:
            a, spec = args[i], specs[i]
            kind = spec[0]
            if kind == "array":
                if type(a) is not np.ndarray or a.ndim != spec[2] or a.dtype != spec[1]:
                    return False
                flags = a.flags
                if not flags.aligned or (spec[3] and not flags.c_contiguous):
                    return False
            elif kind == "int":
                if type(a) is not int and (not isinstance(a, np.integer) or isinstance(a, np.bool_)):
                    return False
            elif type(a) is not float and not isinstance(a, np.floating):
                return False
        self.last = args
        return True


def _matches(signature: tuple, args: tuple) -> bool:
    """Whether ``args`` fit ``signature`` (a fresh check: nothing remembered)."""
    return _Check(signature).accepts(args)


def _folder() -> Path:
    return Path(os.environ.get(DIR_VARIABLE) or PACKAGE_DIR)


_loaded: dict[str, object] = {}


def record(folder: Path | None = None) -> dict | None:
    """The build's record (``_aot.json``) in ``folder`` when it is there and fresh, else ``None``."""
    folder = Path(folder or _folder())
    try:
        rec = json.loads((folder / f"{MODULE}.json").read_text())
    except (OSError, ValueError):
        return None
    if rec.get("python") != sys.implementation.cache_tag or rec.get("digest") != source_digest(rec.get("sources", [])):
        return None
    return rec


def _ahead_of_time(module: str, name: str):
    """The ahead-of-time build of ``module.name`` (an :class:`AheadOfTime`), or ``None`` where there is
    no fresh build holding it."""
    folder = _folder()
    key = str(folder)
    if key not in _loaded:
        _loaded[key] = _import_build(folder)
    rec, ext = _loaded[key] or (None, None)
    if rec is None:
        return None
    entries = rec["functions"].get(f"{module}:{name}")
    if not entries:
        return None
    if any(e.get("extension") == ROBOT_MODULE for e in entries):
        robot_key = f"{key}:{ROBOT_MODULE}"
        if robot_key not in _loaded:
            _load_mujoco_globally()
            _loaded[robot_key] = _import_extension(folder, ROBOT_MODULE)
        ext = _loaded[robot_key]
        if ext is None:
            return None
    builds = [(tuple(_signature(s) for s in e["signature"]), getattr(ext, e["symbol"])) for e in entries]
    return AheadOfTime(module, name, builds)


def library_path(package: str, pattern: str) -> str:
    """The path of a shared library that ``package`` ships beside its modules (``pattern``: its file name, a glob),
    found without importing the package; ImportError where there is none."""
    import glob

    spec = importlib.util.find_spec(package)
    found = sorted(glob.glob(os.path.join(os.path.dirname(spec.origin), pattern))) if spec and spec.origin else []
    if not found:
        raise ImportError(f"no {pattern} beside the {package} package")
    return found[0]


def _load_mujoco_globally() -> None:
    """MuJoCo's C library (the one the ``mujoco`` package ships), its symbols made visible to what loads next."""
    import ctypes

    ctypes.CDLL(library_path("mujoco", "libmujoco.so*"), mode=os.RTLD_GLOBAL | os.RTLD_NOW)


def _import_build(folder: Path):
    rec = record(folder)
    if rec is None:
        return None
    ext = _import_extension(folder, MODULE)
    return None if ext is None else (rec, ext)


def _import_extension(folder: Path, name: str):
    """The extension module ``name`` of a build in ``folder``, or None where it is absent or does not load."""
    import importlib.util

    found = sorted(folder.glob(f"{name}.{sys.implementation.cache_tag}*.so")) or sorted(folder.glob(f"{name}.*.so"))
    if not found:
        return None
    spec = importlib.util.spec_from_file_location(f"scpg.{name}", found[0])
    ext = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(ext)
    except ImportError:
        return None
    return ext


def _signature(spec: list):
    return (spec[0], np.dtype(spec[1]), spec[2], spec[3]) if spec[0] == "array" else (spec[0],)


def source_digest(sources: list[str]) -> str:
    """sha256 over the named source files (paths relative to the package's parent folder)."""
    h = hashlib.sha256()
    root = PACKAGE_DIR.parent
    for rel in sources:
        h.update(rel.encode() + b"\0")
        try:
            h.update((root / rel).read_bytes())
        except OSError:
            h.update(b"missing")
    return h.hexdigest()


__all__ = ["HAVE_NUMBA", "AheadOfTime", "compiled", "record", "reset", "thread_count", "using_ahead_of_time"]  # and numba, on first access
