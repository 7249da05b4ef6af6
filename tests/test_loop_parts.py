"""The loop's parts on their own: a real arm's way home (a walking pace toward home, done when there, given up and
said when it stops getting closer, stopped by STOP), a task's set-up (laid out only once the arm is at rest) and
scoring (what an attempt achieved, kept until a reset)."""
from __future__ import annotations

import numpy as np

from lila_core import RobotState
from lila_core.homing import HOMING_PATIENCE_S, SPEED, Homing
from lila_core.setting_up import REST_SPEED, SET_UP_PATIENCE_S, SettingUp


def _at(q, dq=None):
    q = np.asarray(q, dtype=float)
    dq = np.zeros_like(q) if dq is None else np.asarray(dq, dtype=float)
    return RobotState(q=q, dq=dq, ee_pose=np.zeros(7), gripper=0.0, t=0.0)


def test_homing_drives_toward_home_at_a_walking_pace_and_ends_there():
    warned = []
    h = Homing(lambda key, msg: warned.append(key))
    h.start(np.zeros(3))
    v = h.command(_at([1.0, -0.1, 0.0]), now=0.0).joint_velocity
    assert v[0] == -SPEED and abs(v[1] - 0.2) < 1e-12 and v[2] == 0.0 and h.active  # toward home, the far joint capped
    q, t = np.array([1.0, -0.1, 0.0]), 0.0
    while h.active and t < 10:
        q = q + h.command(_at(q), now=t).joint_velocity * 0.05
        t += 0.05
    assert not h.active and np.max(np.abs(q)) < 0.011 and not warned


def test_an_arm_that_gets_no_closer_is_given_up_on_and_said_once():
    warned = []
    h = Homing(lambda key, msg: warned.append((key, msg)))
    h.start(np.zeros(2))
    blocked = _at([0.5, 0.0])  # the command is sent, the arm does not move
    t = 0.0
    while h.active:
        cmd = h.command(blocked, now=t)
        t += 0.05
    assert HOMING_PATIENCE_S <= t <= HOMING_PATIENCE_S + 0.1
    assert np.all(cmd.joint_velocity == 0) and len(warned) == 1 and "0.50 rad away" in warned[0][1]


def test_stop_ends_homing():
    h = Homing(lambda key, msg: None)
    h.start(np.ones(2))
    h.stop()
    assert not h.active


def test_a_task_is_set_up_only_once_the_arm_is_at_rest_and_a_slow_rest_is_said():
    warned = []
    s = SettingUp(lambda key, msg: warned.append(key))
    s.ask("pour-coffee")
    moving = _at([0.0, 0.0], dq=[2 * REST_SPEED, 0.0])
    assert s.ready(moving, np.zeros(2), now=0.0) is None and s.pending == "pour-coffee"
    assert s.ready(_at([0.0, 0.0]), np.array([0.1, 0.0]), now=0.1) is None  # still commanded: not at rest
    for k in range(3):
        s.ready(moving, np.zeros(2), now=SET_UP_PATIENCE_S + 0.1 * (k + 1))
    assert warned and set(warned) == {"rest:pour-coffee"}  # one key: the loop's warn says it once
    assert s.ready(_at([0.0, 0.0]), np.zeros(2), now=5.0) == "pour-coffee" and s.pending is None


def test_a_cancelled_set_up_is_not_pending():
    s = SettingUp(lambda key, msg: None)
    s.ask("pick-banana")
    s.cancel()
    assert s.pending is None


class _Scene:
    """Scores by a script: each step's scores in turn."""

    def __init__(self, steps):
        self.steps = iter(steps)

    def score(self, state, task):
        return next(self.steps)


def test_scoring_keeps_what_an_attempt_achieved_and_says_completion_once_per_attempt():
    from lila_core.scoring import Scoring

    scoring = Scoring()
    scene = _Scene([{"grasp": True, "complete": False}, {"grasp": False, "complete": True},
                    {"grasp": False, "complete": False}, {"grasp": False, "complete": True}])
    state = _at([0.0])
    assert not scoring.score(scene, "t", state) and scoring.achieved == {"grasp": True, "complete": False}
    assert scoring.score(scene, "t", state) and scoring.complete  # the step it first completes
    assert not scoring.score(scene, "t", state)  # a banana dropped after the basket: still achieved, said once
    assert scoring.achieved == {"grasp": True, "complete": True}
    scoring.restart()  # a reset, or a new task laid out: afresh
    assert scoring.achieved == {} and scoring.score(scene, "t", state)
    assert not scoring.score(None, "t", state) and not scoring.score(scene, None, state)  # nothing to score
