"""Axis i drives joint i at ``gain`` × its datasheet speed; extra axes are ignored, missing ones are zero."""
from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from lila_core import Command, Controller, Grounded, InputFrame, RobotBackend, RobotState


class DirectConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    gain: float = Field(1.0, gt=0, le=1, description="fraction of the datasheet speed at full deflection")


class DirectController(Controller):
    def __init__(self, config: DirectConfig):
        self.config = config
        self.scale = np.zeros(0)

    def setup(self, robot: RobotBackend) -> None:
        self.scale = self.config.gain * np.asarray(robot.limits().dq_max, dtype=float)
        self.input_axes = robot.dof

    def preview(self, state: RobotState, frame: InputFrame, grounded: Grounded | None) -> Command:
        n = len(self.scale)
        axes = np.zeros(n)
        k = min(n, len(frame.axes))
        axes[:k] = frame.axes[:k]
        return Command(joint_velocity=axes * self.scale)

    def act(self, state: RobotState, frame: InputFrame, grounded: Grounded | None) -> Command:
        return self.preview(state, frame, grounded)
