"""What watches a session step by step (pictures, the displays' hub): any callable of the session time will do;
an :class:`Observer` is also told when the session is about to start."""
from __future__ import annotations


class Observer:
    """A loop observer with a start: ``begin`` runs once the scene is laid out and before the control schedule
    starts (a start picture, a renderer's first frame), outside the session's time."""

    def begin(self) -> None:
        """Nothing to start by default."""

    def __call__(self, now: float) -> None:
        """After every step, with the session time."""
