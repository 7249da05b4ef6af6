"""A scripted expert: placo IK drives the tool through a task's subgoals at a person-like pace.

Style ``il`` is the pure forward demonstration. Style ``paper`` is the paper's latent-action demonstration (its
appendix): reach for the object, pull back to the home pose, reach again and grasp; lift, lower, lift again;
carry; and a pour's tilt turned back and tilted again. Style ``lila`` is this project's earlier variant: back off
8 cm with a turn of the wrist before the grasp, lower and lift after it.
"""
from __future__ import annotations

import math

import numpy as np

from lila_core import Command, RobotState, Subgoal

from .kinematics import HOME
from .scene import quat

SPEED, TURN = 0.12, 0.6  # m/s, rad/s
HOLD_S = 0.6  # gripper closing / opening time
PATIENCE_S = 5.0  # a waypoint not reached by then (blocked by contact) is passed
#: s: how long the hand's wander (``wander``) keeps its direction; it fades within FADE_M of the next waypoint, so
#: grasps, releases and pours stay as precise as without it
WANDER_S, FADE_M = 1.0, 0.1


def _axis_angle(r: np.ndarray) -> tuple[np.ndarray, float]:
    angle = math.acos(max(-1.0, min(1.0, (np.trace(r) - 1) / 2)))
    if angle < 1e-9:
        return np.array([0.0, 0.0, 1.0]), 0.0
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    n = np.linalg.norm(axis)
    if n < 1e-9:  # 180°: any axis orthogonal to the rotation's fixed points
        w, v = np.linalg.eigh(r + r.T)
        return v[:, -1], angle
    return axis / n, angle


def _rotate(axis: np.ndarray, angle: float) -> np.ndarray:
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def _matrix(q: tuple[float, float, float, float]) -> np.ndarray:
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def sweeping(goals: list[Subgoal], rng: np.random.Generator) -> list[Subgoal]:
    """Insert back-off segments before the grasp and after the lift, and a partial return while carrying."""
    out: list[Subgoal] = []
    for i, g in enumerate(goals):
        out.append(g)
        nxt = goals[i + 1] if i + 1 < len(goals) else None
        if g.kind == "move" and nxt is not None and nxt.kind == "move" and i == 0:
            # back off turned away, and line up again: the demonstrations then cover aligning near the object
            back = (g.position[0] - 0.08, g.position[1], g.position[2] + float(rng.uniform(0.04, 0.1)))
            turned = g.orientation
            if g.orientation is not None:
                twist = _rotate(np.array([0.0, 0.0, 1.0]), float(rng.choice([-1, 1]) * rng.uniform(0.3, 0.7)))
                turned = quat(twist @ _matrix(g.orientation))
            out += [Subgoal("move", back, turned, 0.03), Subgoal("move", g.position, g.orientation, 0.02)]
        if i > 0 and goals[i - 1].kind == "grasp" and g.kind == "move":
            low = (g.position[0], g.position[1], g.position[2] - float(rng.uniform(0.05, 0.09)))
            out += [Subgoal("move", low, g.orientation, 0.025), Subgoal("move", g.position, g.orientation, 0.03)]
    return out


def _axis_angle_between(a: Subgoal, b: Subgoal) -> float:
    """The angle between two waypoints' tool axes (a tilt turns it; a turn about it does not)."""
    if a.orientation is None or b.orientation is None:
        return 0.0
    za, zb = _matrix(a.orientation)[:, 2], _matrix(b.orientation)[:, 2]
    return math.acos(max(-1.0, min(1.0, float(za @ zb))))


def repeating(goals: list[Subgoal], home: Subgoal) -> list[Subgoal]:
    """The paper's back-off-and-repeat: the first approach, then ``home`` and the approach again; after the lift,
    down to just above where the object was grasped and up again; after a pour's full tilt (the move whose tool
    axis is farthest from the lift's, past 0.5 rad), back to the last upright waypoint and the tilt again."""
    kinds = [g.kind for g in goals]
    grasp = kinds.index("grasp") if "grasp" in kinds else None
    lift = grasp + 1 if grasp is not None and grasp + 1 < len(goals) and goals[grasp + 1].kind == "move" else None
    tilt = up = None
    if lift is not None:
        after = [i for i in range(lift + 1, len(goals)) if goals[i].kind == "move"]
        angles = {i: _axis_angle_between(goals[lift], goals[i]) for i in after}
        if angles and max(angles.values()) > 0.5:
            tilt = max(angles, key=lambda i: angles[i])
            up = max(i for i in [lift, *after] if i < tilt and (i == lift or angles[i] < 0.3))
    out: list[Subgoal] = []
    for i, g in enumerate(goals):
        out.append(g)
        if i == 0 and g.kind == "move":
            out += [home, g]
        if i == lift and grasp is not None:
            held = goals[grasp].position
            out += [Subgoal("move", (held[0], held[1], held[2] + 0.01), g.orientation, 0.02), g]
        if i == tilt and up is not None:
            out += [goals[up], *goals[up + 1:tilt + 1]]
    return out


class PandaExpert:
    def __init__(self, robot, scene, task: str, style: str, rng: np.random.Generator,  # type: ignore[no-untyped-def]
                 wander: float = 0.0):
        self.robot, self.scene, self.task = robot, scene, task
        goals = scene.subgoals(task)
        self.kin = robot.kin
        if style == "paper":
            home = self.kin.tool_T(HOME)
            self.goals = repeating(goals, Subgoal("move", tuple(float(x) for x in home[:3, 3]),
                                                  quat(home[:3, :3]), 0.03))
        else:
            self.goals = sweeping(goals, rng) if style == "lila" else goals
        self.dt = 1.0 / robot.control_hz
        self.solver = self.kin.solver(self.dt)
        self.frame = self.solver.add_frame_task("panda_grasptarget", np.eye(4))
        self.frame.configure("tool", "soft", 1.0, 1.0)
        self.solver.add_regularization_task(1e-4)
        self.speed = SPEED * float(rng.uniform(0.85, 1.1))
        self.index, self.wait, self.gripper = 0, 0.0, False
        self.spent = 0.0
        #: the hand's drift off the path (m/s), an Ornstein-Uhlenbeck process of standard deviation ``wander`` per
        #: axis: noise injected while recording, after DART (Laskey et al. 2017, CoRL), except that what is recorded
        #: is the motion, drift included (DART labels the expert's own command)
        self.wander, self.drift, self.rng = wander, np.zeros(3), rng

    def act(self, state: RobotState) -> Command | None:
        q = np.asarray(state.q, dtype=float)
        while self.index < len(self.goals):
            g = self.goals[self.index]
            if g.kind in ("grasp", "release"):
                self.gripper = g.kind == "grasp"
                self.wait += self.dt
                if self.wait < HOLD_S:
                    return Command(joint_velocity=np.zeros(7), gripper=self.gripper)
                self.wait = 0.0
                self.index += 1
                continue
            T = self.kin.tool_T(q)
            target_r = _matrix(g.orientation) if g.orientation is not None else T[:3, :3]
            delta = np.asarray(g.position[:3]) - T[:3, 3]
            axis, angle = _axis_angle(target_r @ T[:3, :3].T)
            self.spent += self.dt
            if (np.linalg.norm(delta) < g.tolerance * 0.5 and angle < 0.05) or self.spent > PATIENCE_S:
                self.index += 1
                self.spent = 0.0
                continue
            dist = float(np.linalg.norm(delta))
            step = delta / max(dist, 1e-9) * min(dist, self.speed * self.dt, max(0.3 * dist, 0.004))
            target = T.copy()
            target[:3, 3] += step + self._drift(dist) * self.dt
            target[:3, :3] = _rotate(axis, min(angle, TURN * self.dt)) @ T[:3, :3]
            self.frame.T_world_frame = target
            self.solver.solve(True)
            v = (self.kin.arm_q() - q) / self.dt
            return Command(joint_velocity=v, gripper=self.gripper)
        return None

    def _drift(self, dist: float) -> np.ndarray:
        """This step's wander (m/s), faded near the waypoint ``dist`` m away."""
        if self.wander <= 0:
            return self.drift
        keep = math.exp(-self.dt / WANDER_S)
        self.drift = keep * self.drift + self.wander * math.sqrt(1 - keep ** 2) * self.rng.normal(0.0, 1.0, 3)
        return self.drift * min(1.0, dist / FADE_M)
