"""The backend registry: every backend's name, where it lives, and its declared capabilities.

Backends register through the ``scpg.backends`` entry-point group; each entry point
names a :class:`BackendSpec` (a light object: the simulator itself is imported only
when the backend is built). The built-in ones are declared in ``pyproject.toml``;
an outside package adds one the same way::

    [project.entry-points."scpg.backends"]
    my-engine = "my_package.scpg_backend:SPEC"

with ``SPEC = BackendSpec("my-engine", "my_package.engine", "MyBackend", Capabilities(...))``.
Each engine declares its own spec(s) beside its implementation (``NATIVE`` in
:mod:`scpg.backends.native.engine`, ``BRIAN2`` in :mod:`scpg.backends.brian`, ...), in a
module that imports without its simulator; :data:`BUILTIN` names them for a source tree
that was never installed (no entry points). :func:`register_backend` adds one at run time.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any, Mapping

from scpg.backends.base import Backend, Capabilities
from scpg.errors import ConfigError
from scpg.plugins import EntryPoints

ENTRY_POINT_GROUP = "scpg.backends"


@dataclass(frozen=True)
class BackendSpec:
    """A backend by name: ``module.cls(**options)`` with its capabilities."""

    name: str
    module: str
    cls: str
    capabilities: Capabilities = Capabilities()
    options: Mapping[str, Any] = field(default_factory=dict)

    def build(self, **options) -> Backend:
        """Import the module and build the backend; a missing simulator names the extra to install."""
        try:
            backend = getattr(importlib.import_module(self.module), self.cls)(**{**self.options, **options})
        except ImportError as err:
            extra = self.capabilities.extra
            hint = f"; install it with: pip install 'scpg[{extra}]'" if extra else ""
            raise ConfigError(f"backend = {self.name!r} is not installed ({err}){hint}") from None
        backend.name = self.name
        backend.capabilities = self.capabilities
        return backend


#: The built-in backends: name -> ``module:attribute`` of the spec declared beside each implementation
#: (the same table as the ``scpg.backends`` entry points of pyproject.toml; used where the package runs
#: from a source tree that was never installed).
BUILTIN = {
    "native": "scpg.backends.native.engine:NATIVE",
    "brian2": "scpg.backends.brian:BRIAN2",
    "brian2-cython": "scpg.backends.brian:BRIAN2_CYTHON",
    "brian2-standalone": "scpg.backends.brian:BRIAN2_STANDALONE",
    "nest": "scpg.backends.pynn:NEST",
    "neuron": "scpg.backends.pynn:NEURON",
    "spinnaker": "scpg.backends.pynn:SPINNAKER",
    "spinnaker-emulated": "scpg.backends.spinnaker_emulated:SPINNAKER_EMULATED",
    "loihi-emulated": "scpg.backends.loihi_emulated:LOIHI_EMULATED",
}

#: The backends by name (:class:`~scpg.plugins.EntryPoints` of ``scpg.backends``; run-time ones by
#: :func:`register_backend`).
REGISTRY = EntryPoints(ENTRY_POINT_GROUP, BUILTIN, BackendSpec, "backend")


def clear_cache() -> None:
    """Forget the entry points read so far (after installing a plug-in in a running process; tests)."""
    REGISTRY.clear_cache()


def available_backends() -> list[str]:
    """Names of every registered backend, installed or not (no engine module is imported)."""
    return sorted(REGISTRY.names())


def backend_spec(name: str) -> BackendSpec:
    """The spec registered as ``name``; an unknown name lists the known ones."""
    spec = REGISTRY.get(name)
    if spec is None:
        raise ConfigError(f"backend = {name!r} is unknown; allowed: {REGISTRY.allowed(sort=True)}")   # broken ones apart
    return spec


def capabilities(name: str) -> Capabilities:
    """The declared capabilities of backend ``name`` (its simulator is not imported)."""
    return backend_spec(name).capabilities


def backends_with(**wanted: bool) -> list[str]:
    """Names of the backends whose capabilities have the given values, e.g. ``backends_with(streams=True)``."""
    return [n for n, s in sorted(REGISTRY.loaded().items()) if all(getattr(s.capabilities, k) == v for k, v in wanted.items())]


def check_installed(name: str) -> BackendSpec:
    """Fail fast, naming the extra to install, if backend ``name``'s simulator is missing; imports nothing."""
    from scpg.backends.base import package_version

    spec = backend_spec(name)
    package, extra = spec.capabilities.package, spec.capabilities.extra
    if package and package_version(package) is None:
        hint = f"; install it with: pip install 'scpg[{extra}]'" if extra else ""
        raise ConfigError(f"backend = {name!r} is not installed (no {package}){hint}")
    return spec


def get_backend(name: str, **options) -> Backend:
    """Instantiate backend ``name``; a clear one-line error names the extra to install if it is missing."""
    return backend_spec(name).build(**options)


def register_backend(name: str, module: str, cls: str, capabilities: Capabilities | None = None,
                     **options) -> BackendSpec:
    """Make a backend available by ``name`` (imported lazily, built with ``options``)."""
    spec = BackendSpec(name, module, cls, capabilities or Capabilities(), options)
    REGISTRY.add(name, spec)
    return spec


def unregister_backend(name: str) -> None:
    """Remove a backend added by :func:`register_backend`."""
    REGISTRY.remove(name)
