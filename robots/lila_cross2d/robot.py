"""The cross2d robot: a point with two prismatic 'joints' (x, y), integrated exactly at the control rate."""
from __future__ import annotations

import numpy as np
from pydantic import Field

from lila_core import Command, RobotBackend, RobotConfig, RobotLimits, RobotState


class Cross2DConfig(RobotConfig):
    extent: float = Field(1.5, gt=0, le=100, description="half-width of the square workspace")
    max_speed: float = Field(1.0, gt=0, le=100, description="the 'datasheet' speed of each axis, units/s")
    reset_noise: float = Field(0.0, ge=0, le=1, description="std of the start position around the centre")


class Cross2D(RobotBackend):
    dof = 2

    def __init__(self, config: Cross2DConfig):
        self.config = config
        self.q = np.zeros(2)
        self.dq = np.zeros(2)
        self.t = 0.0

    def limits(self) -> RobotLimits:
        e = self.config.extent
        return RobotLimits(q_min=np.full(2, -e), q_max=np.full(2, e), dq_max=np.full(2, self.config.max_speed))

    def reset(self, seed: int | None = None) -> RobotState:
        noise = self.config.reset_noise
        self.q = np.random.default_rng(seed).normal(0.0, noise, 2) if noise else np.zeros(2)
        self.dq = np.zeros(2)
        return self.state()

    def apply(self, command: Command) -> None:
        v = command.joint_velocity
        self.dq = np.zeros(2) if v is None else np.asarray(v, dtype=float).copy()

    def step(self, dt: float) -> None:
        e = self.config.extent
        self.q = np.clip(self.q + self.dq * dt, -e, e)
        self.t += dt

    def forward(self, q: np.ndarray) -> np.ndarray:
        return np.array([q[0], q[1], 0.0, 0.0, 0.0, 0.0, 1.0])

    def state(self) -> RobotState:
        return RobotState(q=self.q.copy(), dq=self.dq.copy(), ee_pose=self.forward(self.q), gripper=0.0, t=self.t)
