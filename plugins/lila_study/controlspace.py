"""What a control space can do, apart from any user: at states along a task, how much of the motion the task
needs next can the controller produce, and how well does its input steer the tool there.

At each state the task's next waypoint (the scene's subgoals, followed by :class:`Progress`) is the motion
needed. Two numbers answer "can the stick do it":

- **reach**: held inputs (a 5×5 grid over the stick, and none) are followed for ``HORIZON_S``
  through the controller's own preview and the core's safety filter, kinematically; the best tool error met
  on the way, against what a tool moving straight at a demonstration's pace (``PACE_M_S``, ``PACE_RAD_S``)
  would reach in the same time. 1: the stick can make that progress; 0: no input brings the tool closer.
- **the input-to-tool map**: the 6×k map from the stick to the tool's twist at the state (central differences
  at half deflection), its singular values (how fast the stick moves the tool, in m/s per unit deflection,
  rotations weighted by ``TURN_WEIGHT``), its conditioning, and **coverage**: the share of the needed
  direction that lies in the span of what the stick can command (1: aligned with some input).

The measurement is privileged by design (it reads the scene's waypoints): it is a property of the control
space, never a model of a person.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lila_core import InputFrame, RobotLimits, RobotState, Subgoal
from lila_core.safety import SafetyConfig, SafetyFilter

HORIZON_S = 1.0
STEP_S = 0.1  # rollout step: the controller's preview followed in tenths of a second
#: the scripted demonstrations' pace (12 cm/s; 0.6 rad/s asked, 0.5 rad/s once through the safety filter)
PACE_M_S, PACE_RAD_S = 0.12, 0.5
TURN_WEIGHT = 0.1  # m per rad: a tool error of 1 rad counts as 10 cm
WEIGHTS = np.array([1.0, 1.0, 1.0, TURN_WEIGHT, TURN_WEIGHT, TURN_WEIGHT])  # a twist (m/s, rad/s) in metres
AT_GOAL = 0.015  # a state this close to its waypoint (weighted) needs no motion and is not measured
STUCK = 0.2  # a state whose reach is below this is one where the stick cannot make progress
RELEASED_M = 0.08  # the gripper opened this close to the release waypoint is a placing, farther a drop
TURN_PASSED = 0.4  # rad: a turn in place (a tilt) within this of its waypoint is done, the hand within 10 cm


def rotation_error(q: np.ndarray, want: tuple[float, ...] | None) -> np.ndarray:
    """The rotation vector (world frame) that turns orientation ``q`` (xyzw) into ``want``."""
    if want is None:
        return np.zeros(3)
    x1, y1, z1, w1 = want
    x2, y2, z2, w2 = -q[0], -q[1], -q[2], q[3]  # the conjugate of q
    e = np.array([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                  w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2])
    if e[3] < 0:
        e = -e
    n = float(np.linalg.norm(e[:3]))
    return np.zeros(3) if n < 1e-12 else e[:3] / n * 2 * math.atan2(n, e[3])


def flipped(quat: tuple[float, ...]) -> tuple[float, ...]:
    """The orientation turned half a turn about the tool's own z axis: the same grasp for a parallel gripper."""
    x, y, z, w = quat
    return (y, -x, w, -z)


def _wants(goal: Subgoal, symmetric: bool) -> list[tuple[float, ...]]:
    if goal.orientation is None:
        return []
    return [goal.orientation, flipped(goal.orientation)] if symmetric else [goal.orientation]


def errors(pose: np.ndarray, goal: Subgoal, symmetric: bool = False) -> tuple[float, float]:
    """(position error in m, orientation error in rad) of a tool pose against a waypoint; ``symmetric``: either
    of the two grasps a parallel gripper makes in that orientation will do (waypoints before the grasp)."""
    off = float(np.linalg.norm(pose[:3] - np.asarray(goal.position[:3])))
    wants = _wants(goal, symmetric)
    if not wants:
        return off, 0.0
    dot = max(abs(float(np.dot(pose[3:7], w))) for w in wants)
    return off, 2 * math.acos(min(1.0, dot))


def costs(poses: np.ndarray, goal: Subgoal, symmetric: bool = False) -> np.ndarray:
    """The weighted error of many poses (N×7) at once."""
    off = np.linalg.norm(poses[:, :3] - np.asarray(goal.position[:3]), axis=1)
    wants = _wants(goal, symmetric)
    if not wants:
        return off
    dot = np.minimum(1.0, np.max(np.abs(poses[:, 3:7] @ np.asarray(wants).T), axis=1))
    return off + TURN_WEIGHT * 2 * np.arccos(dot)


def cost(pose: np.ndarray, goal: Subgoal, symmetric: bool = False) -> float:
    off, turn = errors(pose, goal, symmetric)
    return off + TURN_WEIGHT * turn


def needed(pose: np.ndarray, goal: Subgoal, symmetric: bool = False) -> np.ndarray:
    """The tool motion (translation, rotation vector) from ``pose`` to the nearer of the waypoint's poses."""
    wants = _wants(goal, symmetric)
    turn = min((rotation_error(pose[3:7], w) for w in wants), key=lambda r: float(np.linalg.norm(r))) \
        if wants else np.zeros(3)
    return np.concatenate([np.asarray(goal.position[:3]) - pose[:3], turn])


def phases(goals: list[Subgoal]) -> list[str]:
    """A name for each waypoint: approach and align before the grasp, lift, carry, place (the last move before
    the release), tilt and untilt (tilting the tool's axis away from how it lifted the object, by more than
    0.3 rad a waypoint, and back; a turn about the axis is a carry), away after the release."""
    grasp = next((i for i, g in enumerate(goals) if g.kind == "grasp"), len(goals))
    release = next((i for i, g in enumerate(goals) if g.kind == "release"), len(goals))
    lifted = goals[grasp + 1] if grasp + 1 < len(goals) else None
    names: list[str] = []
    for i, g in enumerate(goals):
        if g.kind != "move":
            names.append(g.kind)
        elif i < grasp:
            names.append("align" if i == grasp - 1 else "approach")
        elif i > release:
            names.append("away")
        elif i == grasp + 1:
            names.append("lift")
        elif i == release - 1 and release < len(goals):
            names.append("place")
        else:
            assert lifted is not None  # a move after the lift: the grasp has a waypoint after it
            change = _axis_turn(g, lifted) - _axis_turn(goals[i - 1], lifted)
            names.append("tilt" if change > 0.3 else "untilt" if change < -0.3 else "carry")
    return names


def _pose(goal: Subgoal) -> np.ndarray:
    return np.array([*goal.position[:3], *(goal.orientation or (0.0, 0.0, 0.0, 1.0))])


def _axis_turn(a: Subgoal, b: Subgoal) -> float:
    """The angle between two waypoints' tool axes (their z): a tilt turns it, a turn about it (a yaw) does not."""
    if a.orientation is None or b.orientation is None:
        return 0.0
    za, zb = _z_axis(a.orientation), _z_axis(b.orientation)
    return math.acos(max(-1.0, min(1.0, float(np.dot(za, zb)))))


def _z_axis(q: tuple[float, ...]) -> np.ndarray:
    x, y, z, w = q
    return np.array([2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y)])


def _turns(a: Subgoal, b: Subgoal) -> bool:
    """Whether waypoint ``b`` tilts the tool from ``a`` by more than half a radian (a tilt, or the turn back)."""
    return a.kind == b.kind == "move" and _axis_turn(a, b) > 0.5


class Progress:
    """Which waypoint a state is on its way to, from the states so far. A move waypoint is passed when the tool
    reaches it, or when the next one is a move in the same orientation and the tool is past half of the way to
    it (a person need not touch every waypoint of a straight move); a turn within ``TURN_PASSED``. Closing the
    gripper passes the grasp
    (whichever approach waypoints were touched); opening it again passes the release when the moves up to it
    were passed or the tool is within ``RELEASED_M`` of it, and otherwise starts the task again (a missed grasp,
    a drop). The same for an
    expert's, an oracle's or a person's states."""

    def __init__(self, goals: list[Subgoal]):
        self.goals, self.i, self.closed = goals, 0, False
        kinds = [g.kind for g in goals]
        self.grasp = kinds.index("grasp") if "grasp" in kinds else None
        self.release = kinds.index("release") if "release" in kinds else None

    def symmetric(self, i: int) -> bool:
        """Whether waypoint ``i`` comes before the grasp (either grasp of a parallel gripper will do)."""
        return self.grasp is not None and i < self.grasp

    def _passed(self, pose: np.ndarray, i: int) -> bool:
        goal, nxt = self.goals[i], self.goals[i + 1] if i + 1 < len(self.goals) else None
        sym = self.symmetric(i)
        off, turn = errors(pose, goal, sym)
        if off <= max(goal.tolerance, 0.02) and turn <= 0.2:
            return True
        if i and _turns(self.goals[i - 1], goal) and turn <= TURN_PASSED and off <= 0.1:
            return True  # a tilt: the arm cannot hold its hand still through a full turn (nor can the expert)
        if nxt is None or nxt.kind != "move":
            return False
        if _turns(goal, nxt) and not (i and _turns(self.goals[i - 1], goal)):
            # the move before a tilt: passed once the tool is near and has begun to turn toward the tilt
            start, rest = errors(pose, nxt)[1], errors(_pose(goal), nxt)[1]
            return off <= 0.04 and turn > 0.3 and start + turn < rest + 0.3
        if errors(_pose(goal), nxt)[1] > 0.2:
            return False
        return cost(pose, nxt, sym) < 0.5 * cost(_pose(goal), nxt)

    def update(self, pose: np.ndarray, gripper_closed: bool) -> int | None:
        """The index of the waypoint this state heads for (None: the task's waypoints are all passed)."""
        if gripper_closed and not self.closed and self.grasp is not None:
            self.i = max(self.i, self.grasp + 1)
        elif self.closed and not gripper_closed:
            placed = self.release is not None and (self.i >= self.release or float(np.linalg.norm(
                pose[:3] - np.asarray(self.goals[self.release].position[:3]))) < RELEASED_M)
            self.i = self.release + 1 if placed and self.release is not None else 0
        self.closed = gripper_closed
        while self.i < len(self.goals) and self.goals[self.i].kind == "move" and self._passed(pose, self.i):
            self.i += 1
        return self.i if self.i < len(self.goals) else None


def inputs(axes: int) -> list[tuple[float, ...]]:
    """The held inputs tried at each state: the 5×5 grid over the stick's square (full and half deflection,
    corners included) without its centre; one axis: four. Further axes are held at zero."""
    if axes == 1:
        return [(s,) for s in (1.0, -1.0, 0.5, -0.5)]
    steps = (-1.0, -0.5, 0.0, 0.5, 1.0)
    return [(a, b) + (0.0,) * (axes - 2) for a in steps for b in steps if a or b]


@dataclass
class Measured:
    """The control space at one state."""

    phase: str
    reach: float
    position_cm: float  # the position error of the best pose reachable within the horizon (by weighted error)
    angle_deg: float
    sigma: tuple[float, ...]  # singular values of the input-to-tool map (m/s per unit deflection, weighted)
    coverage: float
    #: the same progress made by the path itself over the next ``HORIZON_S`` (what its operator did)
    own: float = math.nan
    #: the control space's geometry here (:mod:`.geometry`; set by the path's measurement)
    shape: Any = None


def measure(robot, controller, grounded, state: RobotState, goal: Subgoal, phase: str,  # type: ignore[no-untyped-def]
            held: list[tuple[float, ...]], limits: RobotLimits, symmetric: bool = False,
            then: np.ndarray | None = None) -> Measured | None:
    """The control space at ``state`` toward ``goal``, each held input's motion through the core's safety
    filter (from rest, as a session's commands pass it); ``then``: the tool poses (N×7) the path itself went
    through over the next ``HORIZON_S``, scored the same way (``own``)."""
    pose0 = robot.forward(state.q)
    c0 = cost(pose0, goal, symmetric)
    if c0 < AT_GOAL:
        return None
    pos0, ang0 = errors(pose0, goal, symmetric)
    ideal = max(0.0, pos0 - PACE_M_S * HORIZON_S) + TURN_WEIGHT * max(0.0, ang0 - PACE_RAD_S * HORIZON_S)
    frames = [InputFrame(axes=h) for h in held]
    qs = [np.asarray(state.q, dtype=float).copy() for _ in held]
    best, best_pose = c0, pose0
    states = [state] * len(held)
    alive = [True] * len(held)
    first: list[np.ndarray] = []
    clock = [0.0]
    filters = [SafetyFilter(SafetyConfig(), limits, STEP_S, lambda: clock[0]) for _ in held]
    for k in range(int(round(HORIZON_S / STEP_S))):
        commands = controller.preview_each(states, frames, grounded)
        for i, cmd in enumerate(commands):
            v = cmd.joint_velocity
            if v is None or not np.all(np.isfinite(v)):
                alive[i] = False
            elif alive[i]:
                filters[i].note_input(frames[i])
                safe = filters[i].filter(cmd, states[i]).command.joint_velocity
                qs[i] = np.clip(qs[i] + np.asarray(safe, dtype=float) * STEP_S, limits.q_min, limits.q_max)
            if k == 0:
                first.append(np.zeros(len(state.q)) if v is None or not alive[i] else np.asarray(v, dtype=float))
        poses = [robot.forward(q) for q in qs]
        c = np.where(alive, costs(np.asarray(poses), goal, symmetric), math.inf)
        if float(c.min()) < best:
            best, best_pose = float(c.min()), poses[int(c.argmin())]
        states = [RobotState(q=q, dq=np.zeros_like(q), ee_pose=p, gripper=state.gripper, t=state.t)
                  for q, p in zip(qs, poses)]
        clock[0] += STEP_S
    reach = float(np.clip((c0 - best) / max(1e-9, c0 - ideal), 0.0, 1.0))
    pos, ang = errors(best_pose, goal, symmetric)
    # the input-to-tool map: central differences of the first step's velocity at half deflection per axis
    w = WEIGHTS
    J = robot.jacobian(state.q)
    k_axes = len(held[0])
    cols = []
    for a in range(k_axes):
        plus = [i for i, h in enumerate(held) if abs(h[a] - 0.5) < 1e-9 and abs(sum(map(abs, h)) - 0.5) < 1e-9]
        minus = [i for i, h in enumerate(held) if abs(h[a] + 0.5) < 1e-9 and abs(sum(map(abs, h)) - 0.5) < 1e-9]
        if plus and minus and J is not None:
            cols.append(w * (J @ (first[plus[0]] - first[minus[0]])))
    sigma: tuple[float, ...] = ()
    coverage = math.nan
    if cols:
        M = np.stack(cols, axis=1)
        u, s, _ = np.linalg.svd(M, full_matrices=False)
        sigma = tuple(float(x) for x in s)
        need = w * needed(pose0, goal, symmetric)
        basis = u[:, s > 1e-6 * max(1e-12, float(s[0]))]
        coverage = float(np.linalg.norm(basis.T @ need) / max(1e-12, float(np.linalg.norm(need))))
    own = math.nan
    if then is not None and len(then):
        own = float(np.clip((c0 - float(costs(then, goal, symmetric).min())) / max(1e-9, c0 - ideal), 0.0, 1.0))
    return Measured(phase, reach, 100 * pos, math.degrees(ang), sigma, coverage, own)


def summarise(rows: list[tuple[str, Measured]]) -> dict:
    """Per task and phase: how many states, the median reach and the share where the stick is stuck, the best
    errors, the map's smallest singular value and conditioning, the coverage of the needed direction, and the
    median progress the path itself made (``own``)."""
    from . import geometry

    out: dict[str, dict] = {}
    for task in dict.fromkeys(t for t, _ in rows):
        mine = [m for t, m in rows if t == task]
        out[task] = {}
        for phase in [*dict.fromkeys(m.phase for m in mine), "all"]:
            ms = mine if phase == "all" else [m for m in mine if m.phase == phase]
            low = [m.sigma[-1] for m in ms if m.sigma]
            cond = [m.sigma[0] / max(1e-12, m.sigma[-1]) for m in ms if len(m.sigma) > 1]
            cov = [m.coverage for m in ms if math.isfinite(m.coverage)]
            own = [m.own for m in ms if math.isfinite(m.own)]
            out[task][phase] = {
                "states": len(ms),
                "reach": float(np.median([m.reach for m in ms])),
                "stuck": float(np.mean([m.reach < STUCK for m in ms])),
                "position_cm": float(np.median([m.position_cm for m in ms])),
                "angle_deg": float(np.median([m.angle_deg for m in ms])),
                "sigma_min": float(np.median(low)) if low else None,
                "condition": float(np.median(cond)) if cond else None,
                "coverage": float(np.median(cov)) if cov else None,
                "own": float(np.median(own)) if own else None,
                **geometry.summary([m.shape for m in ms if m.shape is not None]),
            }
    return out
