"""What a task's attempt achieved: the scene scores each step, and a subtask once achieved stays achieved (a
banana lifted and dropped was still grasped); a reset or a newly laid-out task starts the attempt afresh."""
from __future__ import annotations

from .robot import RobotState
from .scene import Scene


class Scoring:
    """The subtasks achieved in this attempt (``achieved``: name -> bool, in the scene's order)."""

    def __init__(self) -> None:
        self.achieved: dict[str, bool] = {}

    def restart(self) -> None:
        """A new attempt: nothing achieved yet."""
        self.achieved = {}

    @property
    def complete(self) -> bool:
        return bool(self.achieved.get("complete"))

    def score(self, scene: Scene | None, task: str | None, state: RobotState) -> bool:
        """Score ``task`` at ``state``; True on the step it first scores complete in this attempt."""
        if scene is None or task is None:
            return False
        was = self.complete
        for name, ok in scene.score(state, task).items():
            self.achieved[name] = self.achieved.get(name, False) or bool(ok)
        return self.complete and not was
