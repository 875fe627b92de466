"""Pacing a control loop against the wall clock: one pacer for ``scpg robot --realtime`` and ``scpg live``.

Step ``k`` of period ``period_s`` is due ``(k + 1) period_s`` after :meth:`Pacer.start`. After each
step the loop calls :meth:`Pacer.wait`: early, it sleeps until the deadline; late by more than
one period, the step counts as a missed deadline (its due time listed, up to :data:`MAX_LISTED`).
"""

from __future__ import annotations

import time

#: Due times (s) of missed deadlines that a pacer lists (the count is always complete).
MAX_LISTED = 1000


class Pacer:
    """Wall-clock pacing of a loop of period ``period_s`` (s; ``time.perf_counter``, monotonic)."""

    def __init__(self, period_s: float, clock=time.perf_counter, sleep=time.sleep):
        self.period_s, self._clock, self._sleep = period_s, clock, sleep
        self.t0 = None
        self.missed = 0
        self.max_lateness_s = 0.0
        self.missed_at_s: list[float] = []

    def start(self) -> float:
        """Start the clock now; returns the start time (s of the clock)."""
        self.t0 = self._clock()
        return self.t0

    def elapsed_s(self) -> float:
        return self._clock() - self.t0

    def wait(self, due_s: float) -> float:
        """After the step due ``due_s`` (s since :meth:`start`): sleep until then, or count it late; the lateness (s)."""
        late = self._clock() - (self.t0 + due_s)
        if late > 0:
            if late > self.period_s:
                self.missed += 1
                if len(self.missed_at_s) < MAX_LISTED:
                    self.missed_at_s.append(round(float(due_s), 6))
            self.max_lateness_s = max(self.max_lateness_s, late)
        else:
            self._sleep(-late)
        return late
