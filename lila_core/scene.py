"""Scenes: the tasks a robot can be asked to do, their subgoals, and how success is scored."""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar, Literal, Protocol

import numpy as np

from .robot import Command, RobotBackend, RobotState

if TYPE_CHECKING:
    from .view import Seen, TaskSheet


@dataclass(frozen=True)
class Subgoal:
    """One step of a task: move the end effector to ``position`` (and ``orientation``), or grasp / release."""

    kind: Literal["move", "grasp", "release"]
    position: tuple[float, ...]
    orientation: tuple[float, float, float, float] | None = None
    tolerance: float = 0.02


class Expert(Protocol):
    """A scripted demonstrator: the next command for a state, or None when the task is done."""

    def act(self, state: RobotState) -> Command | None: ...


class Scene(ABC):
    """Objects around a robot and the tasks defined on them.

    Optional, for the tools around the method: ``default_robot`` (the robot ``lila demos`` and ``lila study``
    use), ``annotations(task)`` (phrasings that label demonstrations), ``requests(task)`` (held-out phrasings a
    simulated user types) and ``expert(robot, task, style, rng)`` (a scripted demonstrator).
    """

    tasks: tuple[str, ...]
    subtasks: tuple[str, ...] = ("complete",)  # the scored subset of reach, grasp, bring, complete
    default_robot: str | None = None
    #: the model folder of each learned controller trained on this scene (controller type -> folder), which a
    #: study uses for a method given without one
    models: ClassVar[dict[str, Path]] = {}
    #: where a person at the robot looks from (world frame; None: not said): a position along that line of sight
    #: is judged worse than across it
    viewpoint: tuple[float, float, float] | None = None

    def setup(self, robot: RobotBackend) -> None:
        """Attach to the robot once (spawn objects); raise LilaError if the robot does not fit the scene."""

    @abstractmethod
    def reset(self, seed: int | None = None) -> None:
        """Place objects for a new episode."""

    @abstractmethod
    def subgoals(self, task: str) -> list[Subgoal]:
        """The ordered subgoals of a task from where the objects are now, for the scripted expert and the
        oracle operator (never a simulated person: it plans from ``sheet``); the list keeps its length and kinds
        through an episode, so an index into it is a phase."""

    @abstractmethod
    def score(self, state: RobotState, task: str) -> dict[str, bool]:
        """Which of ``subtasks`` are achieved now."""

    def held(self, task: str) -> bool | None:
        """Whether the task's object is in the gripper now, from the physics (None: not known). Only the oracle
        operator (a labelled ceiling) reads it; a simulated person sees whether the object follows the hand."""
        return None

    def visible(self) -> dict[str, Seen]:
        """Every object a person could see, by name, with its pose now (``lila_core.view``); optional."""
        return {}

    def hidden(self) -> set[str]:
        """Which of ``visible()`` a person at the robot cannot see now (inside an opaque container, behind the
        arm); a person's view leaves them out. Optional: by default nothing is hidden."""
        return set()

    def sheet(self, task: str) -> TaskSheet | None:
        """The task in visible terms, as a study's participant reads it (``lila_core.view.TaskSheet``); a simulated
        person plans from it and from what it sees. None: the scene does not describe its tasks."""
        return None

    def arrange(self, task: str) -> None:
        """Task-specific layout after a reset (e.g. the bowl on the tray for a pouring task); optional."""

    def annotations(self, task: str) -> list[str]:
        """Phrasings that label demonstrations of ``task``."""
        raise NotImplementedError(f"{type(self).__name__} has no built-in annotations")

    def requests(self, task: str) -> list[str]:
        """Held-out phrasings a simulated user types for ``task``; by default the annotations."""
        return self.annotations(task)

    def expert(self, robot: RobotBackend, task: str, style: str, rng: np.random.Generator) -> Expert:
        """A scripted demonstrator of ``task`` in ``style``: 'il' pure forward, 'paper' the paper's back off and
        repeat, 'lila' this project's earlier back-and-forth (a scene may treat the last two alike)."""
        raise NotImplementedError(f"{type(self).__name__} has no scripted expert")
