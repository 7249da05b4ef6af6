"""The loop owns time: components call :func:`now` so a session behaves the same in real and simulated time."""
from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager


class Clock:
    """Monotonic seconds since the clock started."""

    def __init__(self) -> None:
        self._start = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._start

    def restart(self) -> None:
        """Count from now: a session's time starts with its first step, not with the set-up before it."""
        self._start = time.monotonic()


class SimClock(Clock):
    """Simulated time, set by the loop to (steps × control period)."""

    def __init__(self, t: float = 0.0) -> None:
        self.t = t

    def now(self) -> float:
        return self.t

    def restart(self) -> None:
        self.t = 0.0


_current: Clock | None = None
_fallback = Clock()


def now() -> float:
    """The running loop's time; outside a loop, seconds since import."""
    return (_current or _fallback).now()


@contextmanager
def use(clock: Clock) -> Iterator[Clock]:
    """Make ``clock`` the one :func:`now` reads for the duration of a session."""
    global _current
    previous, _current = _current, clock
    try:
        yield clock
    finally:
        _current = previous
