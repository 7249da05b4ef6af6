"""The cross scene: start at the centre; each task is one end of the cross, complete within ``radius``."""
from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from lila_core import LilaError, RobotBackend, RobotState, Scene, Subgoal
from lila_core.view import Opening, Seen, TaskSheet

from .expert import CrossExpert
from .language import ANNOTATIONS, REQUESTS

DIRECTIONS = {"up": (0.0, 1.0), "down": (0.0, -1.0), "left": (-1.0, 0.0), "right": (1.0, 0.0)}


class CrossConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    distance: float = Field(1.0, gt=0, le=10, description="distance of each goal from the centre")
    radius: float = Field(0.1, gt=0, le=1, description="how close to the goal counts as complete")


class CrossScene(Scene):
    tasks = tuple(DIRECTIONS)
    subtasks = ("complete",)
    default_robot = "cross2d"

    def __init__(self, config: CrossConfig):
        self.config = config

    def goal(self, task: str) -> np.ndarray:
        return np.asarray(DIRECTIONS[task]) * self.config.distance

    def setup(self, robot: RobotBackend) -> None:
        if robot.dof != 2:
            raise LilaError(f"the cross scene needs a planar robot with 2 axes, not {robot.dof} joints")

    def reset(self, seed: int | None = None) -> None:
        """The goals are fixed; nothing to place."""

    def subgoals(self, task: str) -> list[Subgoal]:
        gx, gy = self.goal(task)
        return [Subgoal("move", (float(gx), float(gy), 0.0), tolerance=self.config.radius)]

    def visible(self) -> dict[str, Seen]:
        """The four marks at the ends of the cross."""
        marks: dict[str, Seen] = {}
        for task in self.tasks:
            gx, gy = self.goal(task)
            marks[task] = Seen((float(gx), float(gy), 0.0))
        return marks

    def sheet(self, task: str) -> TaskSheet:
        return TaskSheet(task=task, kind="reach", object=task, target=task,
                         opening=Opening((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (self.config.radius,)),
                         words=f"Move the point to the {task} end of the cross.")

    def score(self, state: RobotState, task: str) -> dict[str, bool]:
        return {"complete": bool(np.linalg.norm(state.q[:2] - self.goal(task)) <= self.config.radius)}

    def annotations(self, task: str) -> list[str]:
        return list(ANNOTATIONS[task])

    def requests(self, task: str) -> list[str]:
        return list(REQUESTS[task])

    def expert(self, robot: RobotBackend, task: str, style: str, rng: np.random.Generator) -> CrossExpert:
        return CrossExpert(self.goal(task), style, rng, self.config.radius)
