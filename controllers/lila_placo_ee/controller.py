"""The ``endeff`` controller: the 2-DoF input drives two end-effector velocity axes at a time.

Modes (x, y), (z, roll), (pitch, yaw), cycled by the ``mode`` event. Every step placo's KinematicsSolver solves a
QP with a frame task that moves the tool by twist × dt, under joint-position and joint-velocity limits. Near a
singularity (low manipulability) a motion that would lower the manipulability further is slowed, and halted before
one; a motion that keeps or raises it is not, so the arm can always back out. A failed solve is a
``controller_fault`` for that step, never a crash.

It knows the arm only through ``RobotBackend``: the URDF of ``robot.description()`` for its own placo model, and
``robot.jacobian(q)`` for the manipulability.
"""
from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from lila_core import Command, Controller, Grounded, InputFrame, LilaError, RobotBackend, RobotState

from .placo_model import PlacoArm

MODES = (("x", "y"), ("z", "roll"), ("pitch", "yaw"))
AXIS = {"x": 0, "y": 1, "z": 2, "roll": 3, "pitch": 4, "yaw": 5}


class TwistSolverConfig(BaseModel):
    """How ``TwistSolver`` turns a twist into joint velocities: how far inside the joint limits it plans, and where
    a motion further into a singularity is slowed and refused."""

    model_config = ConfigDict(extra="forbid")
    # The breakfast tasks need postures well below the 0.04 / 0.01 these once were: the expert's every grasp of the
    # cereal bowl near the base lies at 0.005-0.011 (its coffee pours dip to 0.0002, below even these: a pour has
    # to pass that dip another way; docs/breakfast.md).
    slow_manipulability: float = Field(0.004, gt=0, description="below this manipulability, slow a motion that "
                                       "would lower it further")
    halt_manipulability: float = Field(0.001, gt=0, description="below this, refuse a motion that would lower it "
                                       "further (one that raises it, out of the singularity, goes on)")
    limit_margin: float = Field(0.12, ge=0, le=0.5, description="the QP keeps each joint this far (rad) inside "
                                "the robot's limits: keep it above the safety filter's joint_limit_margin (0.1), "
                                "where the filter stops a joint moving toward its limit and the tool would stop "
                                "short")

    @model_validator(mode="after")
    def _slow_above_halt(self) -> TwistSolverConfig:
        if self.slow_manipulability <= self.halt_manipulability:
            raise ValueError(f"slow_manipulability ({self.slow_manipulability:g}) must be above "
                             f"halt_manipulability ({self.halt_manipulability:g}): the arm slows before it halts")
        return self


class EndEffConfig(TwistSolverConfig):
    linear_speed: float = Field(0.15, gt=0, le=0.25, description="m/s at full deflection")
    angular_speed: float = Field(0.5, gt=0, le=1.0, description="rad/s at full deflection")


def manipulability(jac: np.ndarray) -> float:
    return float(np.sqrt(max(np.linalg.det(jac @ jac.T), 0.0)))


class TwistSolver:
    """A tool twist to joint velocities: one QP step of the arm's placo model toward the tool moved by twist × dt,
    slowed and halted near a singularity (``TwistSolverConfig``). Shared by this plugin's controllers, whose command
    is the tool's motion: ``endeff`` and ``lila-tool`` / ``nolang-tool`` (``latent.py``)."""

    def __init__(self, robot: RobotBackend, who: str, config: TwistSolverConfig):
        description = robot.description()
        if description is None or robot.jacobian(np.zeros(robot.dof)) is None:
            raise LilaError(f"the {who} controller needs a robot with a kinematic description and a Jacobian; "
                            f"{type(robot).__name__} has none")
        if len(description.joints) != robot.dof:
            raise LilaError(f"the robot's description names {len(description.joints)} joints, it drives {robot.dof}")
        self.robot = robot
        self.slow, self.halt = config.slow_manipulability, config.halt_manipulability
        self.period = 1.0 / robot.control_hz
        limits = robot.limits()
        lo, hi = np.asarray(limits.q_min, float), np.asarray(limits.q_max, float)
        if lo.shape != (robot.dof,) or hi.shape != (robot.dof,):
            raise LilaError(f"the robot declares limits for {lo.size} and {hi.size} joints, it drives {robot.dof}")
        margin = np.minimum(config.limit_margin, 0.25 * (hi - lo))  # a short range keeps room to move
        self.arm = PlacoArm(description, self.period, (lo + margin, hi - margin))

    def _manipulability(self, q: np.ndarray) -> float:
        jac = self.robot.jacobian(q)
        assert jac is not None  # checked when built
        return manipulability(jac)

    def solve(self, q: np.ndarray, twist: np.ndarray) -> np.ndarray:
        """Joint velocities (rad/s) that move the tool by ``twist`` (m/s, rad/s; world frame, at the tool)."""
        if not np.any(twist):
            return np.zeros(self.robot.dof)
        dq = self._step(q, twist)
        m = self._manipulability(q)
        # the way it starts (a tenth of the step): a whole step could pass through the singularity and end higher
        if m < self.slow and self._manipulability(q + dq * self.period * 0.1) < m:  # further in: slowed, halted
            dq = dq * max(0.0, (m - self.halt) / (self.slow - self.halt))
        return dq

    def _step(self, q: np.ndarray, twist: np.ndarray) -> np.ndarray:
        """The QP's joint velocities toward the tool moved by ``twist`` over one period."""
        T = self.arm.tool(q)
        target = T.copy()
        target[:3, 3] += twist[:3] * self.period
        w = twist[3:] * self.period
        angle = float(np.linalg.norm(w))
        if angle > 0:
            k = w / angle
            K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
            R = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
            target[:3, :3] = R @ T[:3, :3]  # rotate about world axes at the tool
        dq = (self.arm.solve(target) - q) / self.period
        if not np.all(np.isfinite(dq)):
            raise LilaError("IK produced a non-finite solution")
        return dq


class EndEffController(Controller):
    input_axes = 2

    def __init__(self, config: EndEffConfig):
        self.config = config
        self.mode_index = 0
        self.mode = "x-y"

    def setup(self, robot: RobotBackend) -> None:
        self.solver = TwistSolver(robot, "endeff", self.config)

    def reset(self, state: RobotState) -> None:
        self.mode_index, self.mode = 0, "x-y"

    def twist(self, frame: InputFrame, mode_index: int) -> np.ndarray:
        twist = np.zeros(6)
        for axis_name, value in zip(MODES[mode_index], frame.axes[:2]):
            k = AXIS[axis_name]
            twist[k] = value * (self.config.linear_speed if k < 3 else self.config.angular_speed)
        return twist

    def preview(self, state: RobotState, frame: InputFrame, grounded: Grounded | None) -> Command:
        mode = (self.mode_index + ("mode" in frame.events)) % len(MODES)
        twist = self.twist(frame, mode)
        return Command(joint_velocity=self.solver.solve(np.asarray(state.q, dtype=float), twist), ee_twist=twist)

    def act(self, state: RobotState, frame: InputFrame, grounded: Grounded | None) -> Command:
        if "mode" in frame.events:
            self.mode_index = (self.mode_index + 1) % len(MODES)
            self.mode = "-".join(MODES[self.mode_index])
        twist = self.twist(frame, self.mode_index)
        return Command(joint_velocity=self.solver.solve(np.asarray(state.q, dtype=float), twist), ee_twist=twist)
