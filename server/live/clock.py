"""The one clock of the real-time loops, and the pacer that keeps them on time.

Everything that waits on wall time takes a :class:`Clock`; tests give a
:class:`FakeClock` so timing assertions are exact (LeRobot's cadence fixture).
"""

from __future__ import annotations

import threading
import time
from collections import deque


class Clock:
    """Monotonic wall time, s."""

    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, t_s: float) -> None:
        """Sleep until ``now() >= t_s`` (returns at once when already past)."""
        delay = t_s - self.now()
        if delay > 0:
            time.sleep(delay)


class FakeClock(Clock):
    """A clock that only moves when told to: ``sleep_until`` jumps to the target.

    ``advance`` stands in for work that takes time (a slow step, a stall).
    Thread-safe so a loop thread and a test can share it.
    """

    def __init__(self, start_s: float = 0.0) -> None:
        self._t = float(start_s)
        self._lock = threading.Lock()

    def now(self) -> float:
        with self._lock:
            return self._t

    def advance(self, dt_s: float) -> None:
        if dt_s < 0:
            raise ValueError(f"a clock cannot go back: dt_s = {dt_s}")
        with self._lock:
            self._t += dt_s

    def sleep_until(self, t_s: float) -> None:
        with self._lock:
            self._t = max(self._t, t_s)


class Pacer:
    """Fixed-rate ticks on a :class:`Clock`, catching up after a late tick.

    Tick k is due at ``t0 + k·period_s``. :meth:`due` says how many ticks are
    due now (so a loop that was late by 2.5 periods runs 3 steps and stays in
    real time); when more than ``max_catch_up`` are due the schedule is
    re-anchored at now (the sim slows down instead of spiralling) and the
    dropped ticks are counted in ``skipped``. ``lateness`` keeps the last
    lateness values (s, wall time between a tick's due time and when it ran)
    for the jitter bench.
    """

    def __init__(
        self, clock: Clock, period_s: float, max_catch_up: int = 10, history: int = 10_000
    ) -> None:
        if not period_s > 0:
            raise ValueError(f"period_s must be > 0, got {period_s}")
        if max_catch_up < 1:
            raise ValueError(f"max_catch_up must be >= 1, got {max_catch_up}")
        self.clock = clock
        self.period_s = float(period_s)
        self.max_catch_up = int(max_catch_up)
        self.lateness: deque[float] = deque(maxlen=history)
        self.ticks = 0
        self.skipped = 0
        self._t0 = clock.now()
        self._k = 0  # index of the next tick to run

    def start(self) -> None:
        """Anchor tick 0 at now."""
        self._t0 = self.clock.now()
        self._k = 0

    def due(self) -> int:
        """Number of ticks due now (0 if the next one is still ahead)."""
        now = self.clock.now()
        behind = int((now - self._t0) / self.period_s + 1e-9) + 1 - self._k
        if behind <= 0:
            return 0
        self.lateness.append(now - (self._t0 + self._k * self.period_s))
        if behind > self.max_catch_up:
            self.skipped += behind - 1
            self._t0 = now
            self._k = 1
            self.ticks += 1
            return 1
        self._k += behind
        self.ticks += behind
        return behind

    def next_due_s(self) -> float:
        """Clock time at which the next tick is due."""
        return self._t0 + self._k * self.period_s

    def wait(self) -> None:
        """Sleep until the next tick is due."""
        self.clock.sleep_until(self.next_due_s())
