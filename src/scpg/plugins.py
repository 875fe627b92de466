"""Named objects from an entry-point group: the one mechanism behind the backend, format and robot registries.

Each registry is an :class:`EntryPoints`: an entry-point group (``scpg.backends``,
``scpg.exporters``, ``scpg.robots``), the built-in entries as ``module:attribute`` strings
(what pyproject.toml declares, for a source tree that was never installed), the type every
entry must be, and the objects added at run time. Listing names loads nothing; an entry is
loaded (its module imported) on first use and kept. An entry that cannot be loaded is left
out with a warning, so that a broken plug-in never takes the command line down.

A built-in name is loaded from its own ``module:attribute`` without reading the installed
packages' entry points (a tenth of a second with a few hundred packages) or importing
``importlib.metadata`` at all, and a plug-in cannot take a built-in name: it is listed under it
but the built-in is what loads.
"""

from __future__ import annotations

import sys
from contextlib import redirect_stdout
from dataclasses import fields, is_dataclass, replace
from functools import lru_cache, partial, reduce
from importlib import import_module


class EntryPoints:
    """The objects of entry-point ``group``; ``what`` names them in messages (``backend``, ``format``, ``robot``)."""

    def __init__(self, group: str, builtin: dict[str, str], kind: type, what: str):
        self.group, self.builtin, self.kind, self.what = group, dict(builtin), kind, what
        self.runtime: dict[str, object] = {}
        self.failed: dict[str, str] = {}       # name -> why its entry did not load
        self._points = lru_cache(maxsize=1)(self._read_points)
        self._load = lru_cache(maxsize=None)(self._load_one)

    def _read_points(self) -> dict:
        from importlib.metadata import EntryPoint, entry_points

        points = {name: EntryPoint(name, value, self.group) for name, value in self.builtin.items()}
        points.update({ep.name: ep for ep in entry_points(group=self.group)})
        return points

    def _load_one(self, name: str):
        if name in self.builtin:       # ``module:attribute``, imported without reading the installed distributions
            value = self.builtin[name]
            load = partial(_load_value, value)
        else:
            ep = self._points()[name]
            value, load = ep.value, ep.load
        try:
            with redirect_stdout(sys.stderr):     # what a plug-in prints at import never reaches --json's stdout
                obj = load()
        except (Exception, SystemExit) as err:  # a broken plug-in (even one that exits) must not take the CLI down
            return self._broken(name, value, f"cannot be loaded: {type(err).__name__}: {err}")
        if not isinstance(obj, self.kind):
            return self._broken(name, value, f"is a {type(obj).__name__}; allowed: a "
                                             f"{self.kind.__module__}.{self.kind.__qualname__}")
        if is_dataclass(obj) and "name" in {f.name for f in fields(obj)}:
            obj = replace(obj, name=name)      # the entry point's name is the object's
        return obj

    def _broken(self, name: str, value: str, why: str) -> None:
        """Warn once (on stderr) that entry ``name`` does not load, remember it, and load nothing."""
        import warnings

        self.failed[name] = why
        warnings.warn(f"{self.what} entry point {name!r} ({value}) {why}", stacklevel=5)
        return None

    def working(self) -> list[str]:
        """The names whose entries load (this imports every entry's module); :attr:`failed` holds the others."""
        return list(self.loaded())

    def allowed(self, sort: bool = False) -> str:
        """The working names for a message (``sort``: alphabetically), those that failed to load apart."""
        working = self.working()
        broken = [n for n in self.names() if n not in working]
        return ", ".join(map(repr, sorted(working) if sort else working)) + (
            f" (failed to load: {', '.join(broken)})" if broken else "")

    def names(self) -> list[str]:
        """Every registered name: the built-in ones in their order, then the others sorted (nothing is loaded)."""
        return list(dict.fromkeys([*self.builtin, *sorted(self._points()), *sorted(self.runtime)]))

    def get(self, name: str):
        """The object registered as ``name``, or None (unknown, or its entry point cannot be loaded)."""
        if name in self.runtime:
            return self.runtime[name]
        return self._load(name) if name in self.builtin or name in self._points() else None

    def loaded(self) -> dict[str, object]:
        """Every object that loads, by name (this imports every entry's module)."""
        objs = {name: self.get(name) for name in self.names()}
        return {name: obj for name, obj in objs.items() if obj is not None}

    def add(self, name: str, obj) -> None:
        """Register ``obj`` as ``name`` in this process (it overrides an entry point of that name)."""
        self.runtime[name] = obj

    def remove(self, name: str) -> None:
        self.runtime.pop(name, None)

    def clear_cache(self) -> None:
        """Read the entry points again (after installing a plug-in in a running process; tests)."""
        self._points.cache_clear()
        self._load.cache_clear()
        self.failed.clear()


def _load_value(value: str):
    """The object an entry point's ``module:attribute.path`` names (what ``EntryPoint.load`` does)."""
    module, _, attributes = value.partition(":")
    return reduce(getattr, filter(None, attributes.strip().split(".")), import_module(module.strip()))
