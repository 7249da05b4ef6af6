"""Panda kinematics through placo (pinocchio): forward kinematics, the tool Jacobian, and a QP IK solver."""
from __future__ import annotations

import math
import os

import numpy as np

from lila_core import kinematic_urdf

ARM = [f"panda_joint{i}" for i in range(1, 8)]
FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]
TOOL = "panda_grasptarget"  # between the fingertips
HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
# datasheet limits (Franka Emika Panda)
Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
DQ_MAX = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])


def urdf_path() -> str:
    import pybullet_data

    return os.path.join(pybullet_data.getDataPath(), "franka_panda", "panda.urdf")


def quat_from_matrix(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix (in plain floats: it runs for every pose the arm reports
    and every rollout step of the oracle)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = np.asarray(r, dtype=float)[:3, :3].tolist()
    t = r00 + r11 + r22
    if t > 0:
        s = 2.0 * math.sqrt(1.0 + t)
        q = [(r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s, 0.25 * s]
    else:
        d = (r00, r11, r22)
        i = d.index(max(d))  # the first of equal largest, as argmax
        j, k = (i + 1) % 3, (i + 2) % 3
        m = ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22))
        s = 2.0 * math.sqrt(1.0 + m[i][i] - m[j][j] - m[k][k])
        q = [0.0, 0.0, 0.0, (m[k][j] - m[j][k]) / s]
        q[i] = 0.25 * s
        q[j] = (m[j][i] + m[i][j]) / s
        q[k] = (m[k][i] + m[i][k]) / s
    out = np.asarray(q)
    return out / np.linalg.norm(out)


class PandaKinematics:
    def __init__(self) -> None:
        import placo

        self.placo = placo
        self.robot = placo.RobotWrapper("", placo.Flags.ignore_collisions, kinematic_urdf(urdf_path()))
        arm_v = [self.robot.get_joint_v_offset(n) for n in ARM]
        self.v_index = np.asarray(arm_v)

    def set_q(self, q: np.ndarray) -> None:
        for name, value in zip(ARM, q):
            self.robot.set_joint(name, float(value))
        self.robot.update_kinematics()

    def tool_T(self, q: np.ndarray) -> np.ndarray:
        self.set_q(q)
        return self.robot.get_T_world_frame(TOOL).copy()

    def pose(self, q: np.ndarray) -> np.ndarray:
        """Tool position + quaternion (x, y, z, w)."""
        T = self.tool_T(q)
        return np.concatenate([T[:3, 3], quat_from_matrix(T[:3, :3])])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """6×7 tool Jacobian in the world frame, linear rows first."""
        self.set_q(q)
        J = self.robot.frame_jacobian(TOOL, "local_world_aligned")
        return np.asarray(J)[:, self.v_index]

    def solver(self, dt: float):  # type: ignore[no-untyped-def]
        """A KinematicsSolver over the arm joints with joint-position and velocity limits."""
        s = self.placo.KinematicsSolver(self.robot)
        s.mask_fbase(True)
        for f in FINGERS:
            s.mask_dof(f)
        s.enable_joint_limits(True)
        s.enable_velocity_limits(True)
        s.dt = dt
        return s

    def arm_q(self) -> np.ndarray:
        return np.array([self.robot.get_joint(n) for n in ARM])
