"""A task asked for in the middle of a session, laid out once the arm is at rest: until then the loop commands
zero through the filter (its ramp, logged), so the scene's own physics steps never run with the arm moving."""
from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np

from .robot import RobotState

log = logging.getLogger("lila.loop")

#: joint speed (rad/s) below which the arm counts as at rest, for a scene's set-up
REST_SPEED = 0.02
#: how long the arm may take to come to rest for a set-up before the session says so
SET_UP_PATIENCE_S = 3.0


class SettingUp:
    """The task waiting to be laid out (``pending``), and when the arm is ready for it; ``warn(key, message)``
    says an arm that does not come to rest."""

    def __init__(self, warn: Callable[[str, str], None]):
        self.warn = warn
        self.pending: str | None = None
        self._asked: float | None = None  # when the set-up was first tried

    def ask(self, task: str) -> None:
        self.pending, self._asked = task, None

    def cancel(self) -> None:
        """Not wanted any more (a newer instruction, STOP, a reset)."""
        self.pending = None

    def ready(self, state: RobotState, commanded: np.ndarray | None, now: float) -> str | None:
        """The pending task, taken, once the arm is at rest (nothing commanded, every joint slower than
        ``REST_SPEED``); None while it is not (said once after ``SET_UP_PATIENCE_S``)."""
        assert self.pending is not None, "SettingUp.ready: nothing asked for"
        at_rest = not np.any(commanded) and float(np.max(np.abs(state.dq), initial=0.0)) < REST_SPEED
        if self._asked is None:
            self._asked = now
            if not at_rest:
                log.info("holding the arm until it is at rest, to set the scene up for %s", self.pending)
        if not at_rest:
            if now - self._asked > SET_UP_PATIENCE_S:
                self.warn(f"rest:{self.pending}", f"the arm has not come to rest in {SET_UP_PATIENCE_S:g} s; it is "
                                                  f"held still until it does, to set up {self.pending}")
            return None
        task, self.pending = self.pending, None
        return task
