"""The oracle operator (``sim-user`` with ``preset: oracle``): a ceiling on what a control space allows, never a
person. It is given the whole session (``privileged``): the scene's expert waypoints (``Scene.subgoals``), whether
the object is in the hand from the physics (``Scene.held``), and the controller's exact previews of every input.
Reports show its results apart from the simulated person's, labelled as a ceiling.

How it decides: intermittently, every ``interval_s`` (a random period in a range), it judges each candidate
input by where it would take the tool over ``horizon_s`` (exactly, from ``Controller.preview_each``) and holds the
best one until its next correction, with
signal-dependent hand noise. Errors inside ``dead_zone_m`` are not corrected. A ``mode`` press or a gripper
toggle costs ``choice_s`` of reaction time with the stick released. With a dead-man's-handle controller
(``Controller.deadman``, the imitation policy) it holds the stick deflected while the arm makes progress and lets
go when it stalls or the task is done.

Recovery: a grasp that did not take (the object is not in the hand once the lift is under way) → open, back off,
approach again, up to ``tries`` grasps; a dropped object → open and grasp again. It gives up when its tries are
spent; the session's time limit ends the rest.

Timing and noise follow the motor-control literature (see docs/studies.md): intermittent control corrects every
0.2–0.5 s (Gawthrop et al. 2011, Biol. Cybern. 104:31–51), visual feedback arrives ~0.15 s late, hand noise grows
with the command (Harris & Wolpert 1998, Nature 394:780–784), and a choice reaction costs ~0.4 s (Hick 1952).
"""
from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING

import numpy as np

import lila_core
from lila_core import InputDevice, InputFrame, LilaError, RobotState, Subgoal

from .config import SimUserConfig
from .stick import candidates

if TYPE_CHECKING:
    from lila_core.loop import SessionContext
    from lila_core.scene import Scene

#: a rollout follows the previewed motion in steps this long (the oracle's 0.6 s horizon: three previews of every
#: input; at 0.1 s its end-effector studies spent four fifths of their time in the QP solves of its previews)
ROLLOUT_STEP_S = 0.2

class OracleUser(InputDevice):
    plays_person = True
    """The oracle operator: a labelled ceiling, never a person (``preset: oracle``)."""

    privileged = True  # it is given the whole session, not a person's view
    needs_session = True

    def __init__(self, config: SimUserConfig):
        self.practice_s = 0.0  # it needs no practice: it reads the controller's previews
        self.config = config
        self.types_instructions = bool(config.request)  # the session need not ask anyone for one
        self.rng = np.random.default_rng(config.seed)
        self.context: SessionContext | None = None

    def attach(self, context: SessionContext) -> None:
        self.context = context

    @property
    def _session(self) -> SessionContext:
        """The session handed to ``attach`` (``open`` has checked it, and its scene, before any read)."""
        assert self.context is not None
        return self.context

    @property
    def _scene(self) -> Scene:
        scene = self._session.scene
        assert scene is not None  # open() has checked it
        return scene

    # -- the episode ---------------------------------------------------------------------------------------------
    def open(self) -> None:
        if self.context is None or self.context.scene is None:
            raise LilaError("sim-user: needs a scene with subgoals (robot.scene) to know what to do")
        controller = self.context.controller
        self.n_axes = int(self.config.axes or controller.input_axes or 2)
        if self.config.request and self.context.grounded is None:
            self.context.submit_instruction(self.config.request)
        self.deadman = bool(getattr(controller, "deadman", False))
        self.axes: tuple[float, ...] = (0.0,) * self.n_axes
        self.candidates = candidates(self.n_axes, self.config.directions)
        self.history: deque = deque()
        self.phase = 0
        self.busy_until = lila_core.now()  # a reaction under way: stick released until then
        self.queued: list[tuple[float, str]] = []  # (time, event) to press
        self.next_decision = lila_core.now()
        self.tries, self.stuck_s, self.stalled_s = 0, 0.0, 0.0
        self.since_grasp: float | None = None
        self.backs = 0  # times it went back a waypoint to come again another way
        self.pressed_at = -math.inf  # when `mode` was last pressed
        self.ban_mode = controller.mode
        self.grasp_z: float | None = None
        self.last: tuple[int, float, float] | None = None  # (candidate, cost when chosen, predicted gain)
        self.banned: dict[int, float] = {}  # candidates that did not do what was expected, until when
        limits = self.context.robot.limits()
        self.q_lo, self.q_hi = np.asarray(limits.q_min) + 0.1, np.asarray(limits.q_max) - 0.1
        self.retreat: Subgoal | None = None
        self.gave_up = False
        self.turn_slack = self.config.align_tolerance  # how much misalignment looks fine; set per waypoint
        self.turning = False  # whether the current waypoint turns the tool (a pour)

    def _goals(self) -> list[Subgoal]:
        task = self._session.task
        return self._scene.subgoals(task) if task else []

    def _press(self, event: str, now: float) -> None:
        """Release the stick, and press after a reaction time."""
        self.axes = (0.0,) * self.n_axes
        self.queued.append((now + self.config.choice_s, event))
        # and look again only once the press has taken effect (a step after it lands)
        self.busy_until = now + self.config.choice_s + (self.config.settle_s if event == "gripper" else 0.1)

    def read(self) -> InputFrame | None:
        now = lila_core.now()
        state = self._session.robot.state()
        self.history.append((now, state))
        while len(self.history) > 1 and self.history[1][0] <= now - self.config.delay_s:
            self.history.popleft()
        seen = self.history[0][1]
        events = {e for t, e in self.queued if t <= now}
        self.queued = [(t, e) for t, e in self.queued if t > now]
        if now >= self.busy_until and not self.gave_up:
            self._act(seen, now)
        return InputFrame(axes=self.axes, events=frozenset(events))

    # -- phases ----------------------------------------------------------------------------------------------
    def _act(self, seen: RobotState, now: float) -> None:
        goals = self._goals()
        if self.phase >= len(goals):
            self.axes = (0.0,) * self.n_axes  # done
            return
        if self._recover(goals, seen, now):
            return
        goal = goals[self.phase]
        closed = self._session.gripper_closed
        if goal.kind in ("grasp", "release"):
            want = goal.kind == "grasp"
            self.phase += 1
            if want:
                self.tries += 1
                self.since_grasp = now
                self.grasp_z = float(self._pose(seen)[2])
            if closed != want:
                self._press("gripper", now)
            return
        target = self.retreat or goal
        matters = self._turn_matters(goals, self.phase) if target is goal else None
        if matters is None or matters == "no":
            target = Subgoal(goal.kind, goal.position, None, goal.tolerance)
        elif matters == "turn":  # pouring: as careful as it can be about where the cup's mouth is
            target = Subgoal(goal.kind, goal.position, goal.orientation, goal.tolerance * self.config.pour_care)
        self.turn_slack = self.config.align_tolerance if matters == "align" else self.config.turn_tolerance
        self.turning = matters == "turn"
        if self._reached(seen, target):
            self.stuck_s = 0.0
            if self.retreat is not None:
                self.retreat = None
            elif self.turning:  # a pour takes time: hold the tilt while it runs out, then go on
                self.axes = (0.0,) * self.n_axes
                self.busy_until = now + self.config.settle_s
                self.phase += 1
            else:
                self.phase += 1
            return
        if now < self.next_decision:
            return
        lo, hi = self.config.interval_s
        self.next_decision = now + float(self.rng.uniform(lo, hi))
        self.axes = self._deadman(seen, target) if self.deadman else self._decide(seen, target, now)

    def _recover(self, goals: list[Subgoal], seen: RobotState, now: float) -> bool:
        """A grasp that did not take, or a dropped object: open, back off, go back to the approach."""
        task = self._session.task
        assert task is not None  # goals (from the task) are not empty here: _act has returned on none
        held = self._scene.held(task)
        grasp_i = next((i for i, g in enumerate(goals) if g.kind == "grasp"), None)
        release_i = next((i for i, g in enumerate(goals) if g.kind == "release"), len(goals))
        if held is None or grasp_i is None or not (grasp_i < self.phase <= release_i):
            return False
        if held:
            return False
        lifted = self.grasp_z is not None and self._pose(seen)[2] > self.grasp_z + 0.03
        waited = self.since_grasp is not None and now - self.since_grasp > self.config.settle_s + 1.0
        if self.phase == grasp_i + 1 and not (lifted or waited):
            return False  # still closing and starting the lift: not yet judged
        if self.tries >= self.config.tries:
            self.gave_up = True
            self.axes = (0.0,) * self.n_axes
            return True
        p = self._pose(seen)
        self.retreat = Subgoal("move", (float(p[0]), float(p[1]), float(p[2] + 0.06)), None, 0.03)
        self.phase = 0
        if self._session.gripper_closed:
            self._press("gripper", now)
        return True

    @staticmethod
    def _turn_matters(goals: list[Subgoal], i: int) -> str:
        """Orientation counts only where the task needs it: lining up for a grasp (the moves before the first
        grasp: "align"), where a waypoint turns the tool (a pour's tilt and its return: "turn"), and after the grasp
        (the later moves that keep its orientation, the carry and the retreat after the release: "align" too, within
        the same slack; a held object turned about the vertical no longer fits where it goes, and a person sees it
        turning)."""
        goal = goals[i]
        if goal.orientation is None:
            return "no"
        grasp_i = next((k for k, g in enumerate(goals) if g.kind == "grasp"), len(goals))
        if i < grasp_i:
            return "align"
        before = next((g for g in reversed(goals[:i]) if g.orientation is not None), None)
        if before is None:
            return "turn"
        assert before.orientation is not None  # chosen for having one
        dot = abs(float(np.dot(goal.orientation, before.orientation)))
        return "turn" if 2 * math.acos(min(1.0, dot)) > 0.3 else "align"

    # -- judging inputs --------------------------------------------------------------------------------------
    def _pose(self, state: RobotState) -> np.ndarray:
        return self._forward(state.q)

    def _forward(self, q: np.ndarray) -> np.ndarray:
        pose = self._session.robot.forward(q)
        if pose is None:
            raise LilaError("sim-user: the robot has no forward kinematics to judge inputs by")
        return pose

    def _errors(self, pose: np.ndarray, goal: Subgoal) -> tuple[float, float]:
        """(position error in m, orientation error in rad beyond what looks aligned)."""
        off = float(np.linalg.norm(pose[:3] - np.asarray(goal.position[:3])))
        if goal.orientation is None or len(pose) < 7:
            return off, 0.0
        dot = abs(float(np.dot(pose[3:7], np.asarray(goal.orientation))))
        return off, max(0.0, 2 * math.acos(min(1.0, dot)) - self.turn_slack)

    def _cost(self, pose: np.ndarray, goal: Subgoal) -> float:
        off, turn = self._errors(pose, goal)
        return off + self.config.turn_weight * turn

    def _reached(self, state: RobotState, goal: Subgoal) -> bool:
        off, turn = self._errors(self._pose(state), goal)
        return off <= goal.tolerance and turn <= 0.0

    def _predict(self, state: RobotState, frames: list[InputFrame],
                 horizon_s: float | None = None) -> list[np.ndarray | None]:
        """Where each input would take the tool over the horizon: the previewed motion followed in steps of
        ``ROLLOUT_STEP_S`` (rollout), or this step's velocity extrapolated (linear)."""
        controller, robot, grounded = self._session.controller, self._session.robot, self._session.grounded
        h = horizon_s or self.config.horizon_s
        steps = max(1, int(round(h / ROLLOUT_STEP_S))) if self.config.judge == "rollout" else 1
        dt = h / steps
        qs = [np.asarray(state.q, dtype=float) for _ in frames]
        alive = [True] * len(frames)
        states = [state] * len(frames)
        for k in range(steps):
            if k:
                states = [RobotState(q=q, dq=np.zeros_like(q), ee_pose=self._forward(q), gripper=state.gripper,
                                     t=state.t) for q in qs]
            commands = controller.preview_each(states, frames, grounded)
            for i, cmd in enumerate(commands):
                v = cmd.joint_velocity
                if v is None or not np.all(np.isfinite(v)):
                    alive[i] = False
                elif alive[i]:  # a joint at its end stop goes no further, as a person sees
                    qs[i] = np.clip(qs[i] + np.asarray(v, dtype=float) * dt, self.q_lo, self.q_hi)
        return [robot.forward(q) if ok else None for q, ok in zip(qs, alive)]

    def _decide(self, state: RobotState, goal: Subgoal, now: float) -> tuple[float, ...]:
        zero = (0.0,) * self.n_axes
        pose = self._pose(state)
        base = self._cost(pose, goal)
        off, turn = self._errors(pose, goal)
        if off < self.config.dead_zone_m and turn <= 0:
            return zero
        frames = [InputFrame(axes=c) for c in self.candidates]
        modal = self._session.controller.mode is not None
        if modal:  # the same inputs after one press of `mode` (a mode-switching controller)
            frames += [InputFrame(axes=c, events=frozenset({"mode"})) for c in self.candidates]
        n = len(self.candidates)
        if self._session.controller.mode != self.ban_mode:  # what did not work in one mode may in another
            self.banned, self.last, self.ban_mode = {}, None, self._session.controller.mode
        self._learn(base, now)
        least = 0.25 * self.config.dead_zone_m
        gains = self._gains(state, frames, goal, base, now)
        if np.max(gains) < least:  # nothing helps soon: look further ahead, where the motion may curve back
            gains = self._gains(state, frames, goal, base, now, 3 * self.config.horizon_s) / 3
        here = int(np.argmax(gains[:n]))
        there = n + int(np.argmax(gains[n:])) if modal else here
        # a press costs a reaction time: the next mode must be clearly better, and not right after the last press
        h = self.config.horizon_s
        cooled = now >= self.pressed_at + 2 * self.config.interval_s[1]
        worth = gains[there] * h / (h + self.config.choice_s) > 1.5 * max(gains[here], 0.0) and cooled
        if gains[here] >= least and not (modal and worth):
            self.stuck_s = 0.0
            self.last = (here, base, float(gains[here]))
            return self._noisy(self.candidates[here])
        if modal and (gains[there] >= least and (worth or gains[here] < least) or
                      gains[here] < least and cooled):  # stuck in this mode: try the next, as a person would
            self.pressed_at = now + self.config.choice_s  # when the press takes effect
            self._press("mode", now)  # nothing in this mode helps enough: press mode, as a person would
            return zero
        # nothing helps: close enough, after a while, counts as there (as it would for a person); far away, go
        # back to the waypoint before and come again another way
        self.stuck_s += self.config.interval_s[0]
        if self.stuck_s >= self.config.patience_s:
            self.stuck_s = 0.0
            if self.retreat is not None:
                self.retreat = None
            elif off <= goal.tolerance * self.config.near_factor and not self.turning:
                self.phase += 1  # (a tilt is never taken as done half-way: a person sees the pour)
            elif self.backs < self.config.tries and self.phase > 0 and self._goals()[self.phase - 1].kind == "move":
                self.backs += 1
                self.phase -= 1
        return zero

    def _gains(self, state: RobotState, frames: list[InputFrame], goal: Subgoal, base: float, now: float,
               horizon_s: float | None = None) -> np.ndarray:
        """How much closer each input would bring the tool, judged over the horizon (banned inputs: -inf)."""
        gains = np.array([-np.inf if p is None else base - self._cost(p, goal)
                          for p in self._predict(state, frames, horizon_s)])
        for i, until in self.banned.items():
            if until > now:
                gains[i] = -np.inf
        return gains

    def _learn(self, cost_now: float, now: float) -> None:
        """An input that made things worse than expected is not tried again for a while (a person sees that it
        did not work here)."""
        if self.last is None:
            return
        chosen, cost_then, predicted = self.last
        self.last = None
        if cost_then - cost_now < 0.2 * predicted:
            self.banned[chosen] = now + 4 * self.config.interval_s[1]

    def _deadman(self, state: RobotState, goal: Subgoal) -> tuple[float, ...]:
        """Hold the stick while the arm makes progress toward the phase; let go when it stalls."""
        speed = float(np.linalg.norm(state.dq))
        self.stalled_s = self.stalled_s + self.config.interval_s[0] if speed < 0.01 and any(self.axes) else 0.0
        if self.stalled_s >= self.config.stall_s:
            self.gave_up = True
            return (0.0,) * self.n_axes
        return self._noisy((1.0,) + (0.0,) * (self.n_axes - 1))

    def _noisy(self, axes: tuple[float, ...]) -> tuple[float, ...]:
        a = np.asarray(axes, dtype=float)
        std = self.config.noise * np.abs(a) + self.config.noise_floor * (a != 0)
        return tuple(float(x) for x in np.clip(a + self.rng.normal(0.0, 1.0, a.shape) * std, -1.0, 1.0))
