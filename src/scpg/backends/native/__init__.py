"""The built-in engine (the default backend)."""

from scpg.backends.native.engine import NativeBackend, NativeSession

__all__ = ["NativeBackend", "NativeSession"]
