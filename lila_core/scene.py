"""Scenes: the tasks a robot can be asked to do, their subgoals, and how success is scored."""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Literal

from .robot import RobotBackend, RobotState


@dataclass(frozen=True)
class Subgoal:
    """One step of a task: move the end effector to ``position`` (and ``orientation``), or grasp / release."""

    kind: Literal["move", "grasp", "release"]
    position: tuple[float, ...]
    orientation: tuple[float, float, float, float] | None = None
    tolerance: float = 0.02


class Scene(ABC):
    """Objects around a robot and the tasks defined on them."""

    tasks: tuple[str, ...]
    subtasks: tuple[str, ...] = ("complete",)  # the scored subset of reach, grasp, bring, complete

    def setup(self, robot: RobotBackend) -> None:
        """Attach to the robot once (spawn objects); raise LilaError if the robot does not fit the scene."""

    @abstractmethod
    def reset(self, seed: int | None = None) -> None:
        """Place objects for a new episode."""

    @abstractmethod
    def subgoals(self, task: str) -> list[Subgoal]:
        """The ordered subgoals of a task, for the scripted expert and the simulated user."""

    @abstractmethod
    def score(self, state: RobotState, task: str) -> dict[str, bool]:
        """Which of ``subtasks`` are achieved now."""
