"""Waiting for an event, not for a time: poll a condition until it holds, with a generous deadline.

A test that sleeps a fixed time and then looks assumes the machine is fast enough; one that waits for
the condition it needs does not. The deadline only turns a hang into a failure.
"""

from __future__ import annotations

import threading
import time

_TICK = threading.Event()       # never set: its wait is the polling interval


def wait_until(condition, timeout_s: float = 120.0, what: str = "the condition", interval_s: float = 0.01) -> None:
    """Return as soon as ``condition()`` is true; fail after ``timeout_s`` (which no healthy run reaches)."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"{what} did not happen within {timeout_s:g} s")
        _TICK.wait(interval_s)
