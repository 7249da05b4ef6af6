"""A simulated person at the joystick.

Every ``reaction_s`` it looks at the arm as it was ``delay_s`` ago, asks the controller what each candidate
input would do (``preview``: the way a person learns what a stick direction does), and holds the input that
brings the end effector closest to its current subgoal over a short look-ahead, with hand noise. It toggles the
gripper when the scene's next subgoal is a grasp or a release, and, with a mode-switching controller, presses
``mode`` when an input in the next mode would help more than anything in the current one. It sees what a person sees — the arm, the scene,
its own intent — never the model's internals.
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

import lila_core
from lila_core import InputDevice, InputFrame, LilaError


class SimUserConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    seed: int = Field(0, description="the user's own randomness (noise, hesitation)")
    reaction_s: float = Field(0.2, gt=0, le=2, description="how often the user revises the input")
    delay_s: float = Field(0.15, ge=0, le=2, description="perception delay: decisions use the arm as it was")
    noise: float = Field(0.05, ge=0, le=1, description="std of hand noise on each axis")
    lookahead_s: float = Field(0.5, gt=0, le=5, description="how far ahead an input's effect is judged")
    axes: int | None = Field(None, ge=1, le=6, description="input axes (default: what the controller reads)")
    directions: int = Field(8, ge=4, le=64, description="candidate directions for a 2-axis input")
    min_progress: float = Field(0.002, ge=0, description="below this predicted gain (m) the user holds still")
    turn_weight: float = Field(0.1, ge=0, description="metres of error one radian of orientation error counts as")
    patience_s: float = Field(1.0, gt=0, le=30, description="stuck this long near a waypoint: take it as reached")
    near_factor: float = Field(3.0, ge=1, le=20, description="'near' is within this many times its tolerance")


class SimUser(InputDevice):
    def __init__(self, config: SimUserConfig):
        self.config = config
        self.rng = np.random.default_rng(config.seed)
        self.context = None
        self.axes: tuple[float, ...] = ()
        self.next_decision = 0.0
        self.subgoal = 0
        self.history: deque = deque()
        self.pending: set[str] = set()
        self.stuck_s = 0.0

    def attach(self, context) -> None:  # type: ignore[no-untyped-def]
        self.context = context

    def open(self) -> None:
        if self.context is None or self.context.scene is None:
            raise LilaError("sim-user: needs a scene with subgoals (robot.scene) to know what to do")
        n = self.config.axes or self.context.controller.input_axes or 2
        self.n_axes = int(n)
        self.axes = (0.0,) * self.n_axes
        self.candidates = self._candidates(self.n_axes)
        self.subgoal, self.next_decision = 0, lila_core.now()
        self.history.clear()

    def _candidates(self, n: int) -> list[tuple[float, ...]]:
        if n == 1:
            return [(-1.0,), (-0.5,), (0.5,), (1.0,)]
        out = []
        for k in range(self.config.directions):
            a = 2 * math.pi * k / self.config.directions
            for r in (0.5, 1.0):
                v = [0.0] * n
                v[0], v[1] = r * math.cos(a), r * math.sin(a)
                out.append(tuple(v))
        return out

    def _target(self) -> tuple[list, int]:
        task = self.context.task
        goals = self.context.scene.subgoals(task) if task else []
        return goals, min(self.subgoal, len(goals))

    def read(self) -> InputFrame | None:
        now = lila_core.now()
        robot = self.context.robot
        state = robot.state()
        self.history.append((now, state))
        while len(self.history) > 1 and self.history[1][0] <= now - self.config.delay_s:
            self.history.popleft()
        seen = self.history[0][1]
        events: set[str] = set()
        goals, i = self._target()
        if i < len(goals) and goals[i].kind in ("grasp", "release"):
            want_closed = goals[i].kind == "grasp"
            if self.context.gripper_closed != want_closed:
                events.add("gripper")
            self.subgoal += 1
            self.axes = (0.0,) * self.n_axes
        elif now >= self.next_decision:
            self.next_decision = now + self.config.reaction_s
            self.axes = self._decide(seen, goals, i)
        if self.pending:
            events |= self.pending
            self.pending = set()
        return InputFrame(axes=self.axes, events=frozenset(events))

    def _error(self, pose: np.ndarray, goal) -> float:  # type: ignore[no-untyped-def]
        """Distance to a subgoal as a person judges it: position, plus orientation when the subgoal has one."""
        err = float(np.linalg.norm(pose[:3] - np.asarray(goal.position[:3])))
        if goal.orientation is not None and self.config.turn_weight > 0 and len(pose) >= 7:
            dot = abs(float(np.dot(pose[3:7], np.asarray(goal.orientation))))
            err += self.config.turn_weight * 2 * math.acos(min(1.0, dot))
        return err

    def _decide(self, state, goals, i) -> tuple[float, ...]:  # type: ignore[no-untyped-def]
        robot = self.context.robot
        while i < len(goals) and goals[i].kind == "move":
            here = robot.forward(state.q)
            if here is None:
                raise LilaError("sim-user: the robot has no forward kinematics to judge inputs by")
            off = float(np.linalg.norm(here[:3] - np.asarray(goals[i].position[:3])))
            turned_off = self._error(here, goals[i]) - off  # the orientation part of the error
            if off > goals[i].tolerance or turned_off > self.config.turn_weight * 0.15:
                break
            i = self.subgoal = i + 1
        if i >= len(goals) or goals[i].kind != "move":
            return (0.0,) * self.n_axes
        goal = goals[i]
        base = self._error(robot.forward(state.q), goal)
        # inputs in the current mode, and the same inputs after one press of `mode` (for mode-switching controllers)
        frames = [InputFrame(axes=c) for c in self.candidates]
        modal = self.context.controller.mode is not None
        if modal:
            frames += [InputFrame(axes=c, events=frozenset({"mode"})) for c in self.candidates]
        commands = self.context.controller.preview_many(state, frames, self.context.grounded)
        gains = []
        for frame, cmd in zip(frames, commands):
            v = cmd.joint_velocity
            if v is None or not np.all(np.isfinite(v)):
                gains.append(-np.inf)
                continue
            gains.append(base - self._error(robot.forward(state.q + np.asarray(v) * self.config.lookahead_s), goal))
        n = len(self.candidates)
        here_best = int(np.argmax(gains[:n]))
        next_best = n + int(np.argmax(gains[n:])) if modal else here_best
        if gains[here_best] >= self.config.min_progress and gains[here_best] >= 0.5 * gains[next_best]:
            chosen = here_best
        elif gains[next_best] >= self.config.min_progress and gains[next_best] > gains[here_best]:
            self.pending.add("mode")  # nothing in this mode helps enough: press mode, as a person would
            return (0.0,) * self.n_axes
        else:
            # no input helps: close enough to this waypoint counts as there, as it would for a person
            self.stuck_s += self.config.reaction_s
            near = np.linalg.norm(robot.forward(state.q)[:3] - np.asarray(goal.position[:3])) <= \
                goal.tolerance * self.config.near_factor
            if near and self.stuck_s >= self.config.patience_s:
                self.subgoal, self.stuck_s = i + 1, 0.0
            return (0.0,) * self.n_axes
        self.stuck_s = 0.0
        noisy = np.asarray(self.candidates[chosen]) + self.rng.normal(0.0, self.config.noise, self.n_axes)
        return tuple(float(x) for x in np.clip(noisy, -1.0, 1.0))
