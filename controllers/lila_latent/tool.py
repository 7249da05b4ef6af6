"""``lila-tool`` / ``nolang-tool``: latent actions decoded as the tool's motion, driven through end-effector
control's QP.

A tool-space decoder (``LatentActionModel.action == "tool_twist"``) learns how the tool moved along the
demonstrations rather than how the joints did; each step its twist goes through the same QP as the ``endeff``
controller (``lila_placo_ee.TwistSolver``: joint-position and joint-velocity limits, slowed near a singularity),
which chooses the joints. Everything else (grounding, the stick, waiting without an instruction) is the joint-space
controllers'.
"""
from __future__ import annotations

import numpy as np
from lila_placo_ee.controller import EndEffConfig, TwistSolver
from pydantic import Field

from lila_core import RobotBackend

from .controller import LearnedConfig, LearnedController

_SINGULAR = EndEffConfig.model_fields


class ToolConfig(LearnedConfig):
    slow_manipulability: float = Field(_SINGULAR["slow_manipulability"].default, gt=0,
                                       description="below this manipulability, slow down (as endeff)")
    halt_manipulability: float = Field(_SINGULAR["halt_manipulability"].default, gt=0,
                                       description="below this, refuse to move further in (as endeff)")


class ToolLatentController(LearnedController):
    action = "tool_twist"

    def __init__(self, config: ToolConfig):
        super().__init__(config)
        self.tool_config = config

    def setup(self, robot: RobotBackend) -> None:
        super().setup(robot)
        c = self.tool_config
        self.solver = TwistSolver(robot, "lila-tool" if self.needs_language else "nolang-tool",
                                  c.slow_manipulability, c.halt_manipulability)

    def _joints(self, states: np.ndarray, decoded: np.ndarray) -> np.ndarray:
        return np.stack([self.solver.solve(q.astype(np.float64), twist) for q, twist in zip(states, decoded)])


class LilaToolController(ToolLatentController):
    needs_language = True


class NoLangToolController(ToolLatentController):
    needs_language = False
