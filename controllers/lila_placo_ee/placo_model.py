"""The controller's own placo model of the arm, built from the URDF a robot describes.

A QP (placo's KinematicsSolver) over the driven joints, under joint-position and joint-velocity limits, with a
soft frame task on the tool; the URDF's other joints (fingers) are masked out of the solve. The position limits
are the ones the robot declares (``RobotBackend.limits``, which the safety filter enforces), not the URDF's, and
can be kept a margin inside them: a QP that plans up to a limit the filter will not let a joint reach asks for
motion that never happens, and the tool stops short.
"""
from __future__ import annotations

import numpy as np

from lila_core import LilaError, RobotDescription, kinematic_urdf


class PlacoArm:
    def __init__(self, description: RobotDescription, dt: float, limits: tuple[np.ndarray, np.ndarray]):
        """``limits``: (q_min, q_max) of the driven joints, the ones the QP plans within."""
        try:
            import placo
        except ImportError:
            raise LilaError("the endeff controller needs placo (pip install placo)") from None
        self.joints = description.joints
        self.wrapper = placo.RobotWrapper("", placo.Flags.ignore_collisions, kinematic_urdf(description.urdf))
        self.solver = placo.KinematicsSolver(self.wrapper)
        self.solver.mask_fbase(True)
        for name in description.other_joints:
            self.solver.mask_dof(name)
        self.limits = (np.asarray(limits[0], float), np.asarray(limits[1], float))
        self._widened = False  # whether the limits last set had to include a posture beyond them
        self._set_limits(*self.limits)
        self.solver.enable_joint_limits(True)
        self.solver.enable_velocity_limits(True)
        self.solver.dt = dt
        self.frame = self.solver.add_frame_task(description.tool_frame, np.eye(4))
        self.frame.configure("tool", "soft", 1.0, 1.0)
        self.solver.add_regularization_task(1e-4)
        self.tool_frame = description.tool_frame

    def _set_limits(self, lo: np.ndarray, hi: np.ndarray) -> None:
        for name, a, b in zip(self.joints, lo, hi):
            self.wrapper.set_joint_limits(name, float(a), float(b))

    def _set(self, q: np.ndarray) -> None:
        for name, value in zip(self.joints, q):
            self.wrapper.set_joint(name, float(value))
        self.wrapper.update_kinematics()
        # a posture already beyond a limit (inside the margin) widens it to the posture for this solve: the joint
        # may not go further, and is not asked to jump back faster than it can (an infeasible QP)
        outside = bool(np.any(q < self.limits[0]) or np.any(q > self.limits[1]))
        if outside or self._widened:
            self._set_limits(np.minimum(self.limits[0], q), np.maximum(self.limits[1], q))
            self._widened = outside

    def tool(self, q: np.ndarray) -> np.ndarray:
        """The tool's 4×4 pose in the world at ``q``."""
        self._set(q)
        return self.wrapper.get_T_world_frame(self.tool_frame).copy()

    def solve(self, target: np.ndarray) -> np.ndarray:
        """Joint positions one QP step toward the tool pose ``target``, from the configuration last set."""
        self.frame.T_world_frame = target
        self.solver.solve(True)
        return np.array([self.wrapper.get_joint(n) for n in self.joints])
