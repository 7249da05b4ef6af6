"""The FR3's numbers (Franka's published datasheet and kinematics) and its forward kinematics in plain numpy.

The FR3's kinematic chain is Franka's modified Denavit-Hartenberg table (Craig's convention: a rotation about x
by alpha, a shift along x by a, a rotation about z by q, a shift along z by d), the flange 0.107 m past joint 7;
the tool frame past the flange is the robot's own ``F_T_EE`` (read from the arm at connection).
"""
from __future__ import annotations

import math

import numpy as np

#: (a, d, alpha) of joints 1-7, then the flange
DH = ((0.0, 0.333, 0.0), (0.0, 0.0, -math.pi / 2), (0.0, 0.316, math.pi / 2), (0.0825, 0.0, math.pi / 2),
      (-0.0825, 0.384, -math.pi / 2), (0.0, 0.0, math.pi / 2), (0.088, 0.0, math.pi / 2))
FLANGE_D = 0.107
#: FR3 datasheet: joint position limits (rad), speed (rad/s), acceleration (rad/s^2), jerk (rad/s^3)
Q_MIN = np.array([-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159])
Q_MAX = np.array([2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159])
DQ_MAX = np.array([2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26])
DDQ_MAX = np.full(7, 10.0)
DDDQ_MAX = np.full(7, 5000.0)
#: the pose a reset drives the arm to (through the safety filter: a real arm never teleports)
HOME = np.array([0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4])


def _link(a: float, d: float, alpha: float, q: float) -> np.ndarray:
    ca, sa, cq, sq = math.cos(alpha), math.sin(alpha), math.cos(q), math.sin(q)
    return np.array([[cq, -sq, 0.0, a], [sq * ca, cq * ca, -sa, -d * sa], [sq * sa, cq * sa, ca, d * ca],
                     [0.0, 0.0, 0.0, 1.0]])


def frames(q: np.ndarray, f_t_ee: np.ndarray) -> list[np.ndarray]:
    """Base-frame transforms of joints 1-7 (each joint's z axis is its rotation axis), then the tool."""
    out, T = [], np.eye(4)
    for (a, d, alpha), qi in zip(DH, np.asarray(q, dtype=float)):
        T = T @ _link(a, d, alpha, float(qi))
        out.append(T)
    flange = T @ _link(0.0, FLANGE_D, 0.0, 0.0)
    out.append(flange @ f_t_ee)
    return out


def tool_pose(q: np.ndarray, f_t_ee: np.ndarray) -> np.ndarray:
    """The tool's 4x4 pose in the base frame."""
    return frames(q, f_t_ee)[-1]


def jacobian(q: np.ndarray, f_t_ee: np.ndarray) -> np.ndarray:
    """6x7 geometric Jacobian of the tool in the base frame, linear rows first."""
    fs = frames(q, f_t_ee)
    p = fs[-1][:3, 3]
    J = np.zeros((6, 7))
    for i in range(7):
        z, o = fs[i][:3, 2], fs[i][:3, 3]
        J[:3, i] = np.cross(z, p - o)
        J[3:, i] = z
    return J


def column_major(values) -> np.ndarray:  # type: ignore[no-untyped-def]
    """libfranka's 4x4 transforms and 6x7 Jacobians come as flat column-major lists."""
    v = np.asarray(values, dtype=float)
    return v.reshape(4, 4, order="F") if v.size == 16 else v.reshape(6, 7, order="F")
