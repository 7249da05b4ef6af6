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
#: the FR3's position-based joint velocity limits (libfranka's, from Franka's FR3 description; franka-sim enforces
#: them): toward q_max a joint moves at most min(DQ_MAX, sqrt(2 DQ_DECEL (q_max - q)) - DQ_OFFSET), mirrored
#: toward q_min. Past them the robot aborts the motion (joint_velocity_violation, its safety controller watching
#: the measured motion, before the motion generator's own joint_motion_generator_velocity_limits_violation)
DQ_OFFSET = np.array([0.30, 0.20, 0.20, 0.30, 0.35, 0.35, 0.35])
DQ_DECEL = np.array([6.0, 2.585, 3.5, 4.0, 17.0, 5.5, 17.0])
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


#: the names the generated URDF gives the driven joints and the tool frame
JOINTS = tuple(f"fr3_joint{i}" for i in range(1, 8))
TOOL = "fr3_tool"


def urdf(f_t_ee: np.ndarray) -> str:
    """A kinematic URDF of the FR3 from the DH table (each joint's origin: a shift along x by a, a rotation
    about x by alpha, a shift along z by d; its axis z), the FR3's joint limits, the tool ``f_t_ee`` past the
    flange: what a kinematics library needs (the end-effector baseline's placo QP), no meshes or masses but a
    token inertia per link, which the kinematics never read."""
    from scipy.spatial.transform import Rotation

    inertial = ('<inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>'
                '</inertial>')
    parts = ['<?xml version="1.0"?>', '<robot name="fr3">', f'<link name="fr3_link0">{inertial}</link>']
    for i, ((a, d, alpha), lo, hi, speed) in enumerate(zip(DH, Q_MIN, Q_MAX, DQ_MAX), start=1):
        xyz = (a, -d * math.sin(alpha), d * math.cos(alpha))
        parts += [f'<link name="fr3_link{i}">{inertial}</link>',
                  f'<joint name="fr3_joint{i}" type="revolute"><parent link="fr3_link{i - 1}"/>'
                  f'<child link="fr3_link{i}"/><origin xyz="{xyz[0]:.6f} {xyz[1]:.6f} {xyz[2]:.6f}" '
                  f'rpy="{alpha:.9f} 0 0"/><axis xyz="0 0 1"/>'
                  f'<limit lower="{lo}" upper="{hi}" velocity="{speed}" effort="87"/></joint>']
    rpy = Rotation.from_matrix(f_t_ee[:3, :3]).as_euler("xyz")
    x, y, z = f_t_ee[:3, 3] + np.array([0.0, 0.0, FLANGE_D])
    parts += [f'<link name="{TOOL}">{inertial}</link>',
              f'<joint name="fr3_tool_joint" type="fixed"><parent link="fr3_link7"/><child link="{TOOL}"/>'
              f'<origin xyz="{x:.6f} {y:.6f} {z:.6f}" rpy="{rpy[0]:.9f} {rpy[1]:.9f} {rpy[2]:.9f}"/></joint>',
              '</robot>']
    return "\n".join(parts)
