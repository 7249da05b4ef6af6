"""A real arm's way home after a reset: driven through the safety filter like any command, given up when it
stops getting closer (a joint blocked, or held by its own limits), so the stick is the person's again."""
from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np

from .robot import Command, RobotState

log = logging.getLogger("lila.loop")

#: how long a real arm driving home may go without getting closer before homing is given up
HOMING_PATIENCE_S = 1.5
REACHED_RAD = 0.01  # every joint this close: home
PROGRESS_RAD = 0.005  # closer by this much counts as getting closer
GAIN, SPEED = 2.0, 0.5  # rad/s per rad of error, and the most any joint is asked for: a walking pace


class Homing:
    """Toward a home pose, one command per step; ``warn(key, message)`` says it was given up."""

    def __init__(self, warn: Callable[[str, str], None]):
        self.warn = warn
        self.target: np.ndarray | None = None
        self._best: tuple[float, float] | None = None  # the closest it came, and when

    @property
    def active(self) -> bool:
        return self.target is not None

    def start(self, home: np.ndarray) -> None:
        self.target, self._best = np.asarray(home, dtype=float), None

    def stop(self) -> None:
        """Stop driving home (STOP: the person's word wins)."""
        self.target, self._best = None, None

    def command(self, state: RobotState, now: float) -> Command:
        """The next step home, or the zero command once home or given up (homing then ends)."""
        assert self.target is not None, "Homing.command: not homing"
        error = self.target - np.asarray(state.q, dtype=float)
        far = float(np.max(np.abs(error)))
        if self._best is None or far < self._best[0] - PROGRESS_RAD:
            self._best = (far, now)
        if far < REACHED_RAD or now - self._best[1] > HOMING_PATIENCE_S:
            self.stop()
            if far < REACHED_RAD:
                log.info("home pose reached")
            else:
                self.warn("homing", f"the arm stopped short of its home pose ({far:.2f} rad away, no closer for "
                                    f"{HOMING_PATIENCE_S:g} s): homing given up, the stick moves it again")
            return Command.zero(len(error))
        return Command(joint_velocity=np.clip(GAIN * error, -SPEED, SPEED))
