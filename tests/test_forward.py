"""The person's forward model shares what it learned across tasks, with the task a feature, and predicts in the
frame its own held-out errors favour: a control space consistent in the object's frame is learned on one task
and carried to another; one consistent in the world's keeps the world's frame (end-effector control does)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from lila_simuser.forward import FRAMES, ForwardModel
from lila_simuser.stick import candidates

STICK = np.array(candidates(2, 16))
#: the control space: stick (u1, u2) -> tool velocity (m/s) in the frame it is consistent in
MAP = np.array([[0.10, 0.00], [0.00, 0.06], [0.03, 0.05]])


def _yaw(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]])


def _frames(rng: np.random.Generator, toward: float) -> np.ndarray:
    """World, a hand turned some random way, and the object's frame facing ``toward`` (rad about vertical)."""
    hand = _yaw(rng.uniform(-math.pi, math.pi)) @ np.diag([1.0, -1.0, -1.0])
    return np.stack([np.eye(3), hand, _yaw(toward)])


def _practise(model: ForwardModel, rng: np.random.Generator, task: str, around: float, frame: str, n: int) -> None:
    """``n`` holds on ``task`` with the object somewhere about the bearing ``around``; the motion is ``MAP``'s in
    ``frame`` (the person is not told which)."""
    for _ in range(n):
        frames = _frames(rng, around + rng.uniform(-0.6, 0.6))
        u = STICK[rng.integers(len(STICK))]
        v = frames[FRAMES.index(frame)] @ (MAP @ u) + rng.normal(0, 0.003, 3)
        model.observe((None, task), rng.normal(around, 0.3, 7), u, np.r_[v, 0.0, 0.0, 0.0], frames, judge=True)


def _error(model: ForwardModel, rng: np.random.Generator, task: str, around: float, frame: str) -> float:
    """The mean error (m/s) of its predictions of every stick direction on ``task``, at 20 states there."""
    errors = []
    for _ in range(20):
        frames = _frames(rng, around + rng.uniform(-0.6, 0.6))
        motion, support = model.predict((None, task), rng.normal(around, 0.3, 7), STICK, frames)
        if not np.all(support > 0):
            return math.inf
        want = (frames[FRAMES.index(frame)] @ (MAP @ STICK.T)).T
        errors.append(np.mean(np.linalg.norm(motion[:, :3] - want, axis=1)))
    return float(np.mean(errors))


@pytest.mark.parametrize("frame", ["object", "world"])
def test_what_is_learned_on_one_task_predicts_another_where_the_control_space_is_the_same(frame):
    rng = np.random.default_rng(3)
    model = ForwardModel()
    assert _error(model, rng, "b", 2.5, frame) == math.inf  # nothing seen: no prediction at all
    _practise(model, rng, "a", 0.0, frame, 300)  # task a only, its object in front; task b's is off to the side
    assert model.frame(None) == frame
    scale = np.mean(np.linalg.norm(MAP @ STICK.T, axis=0))
    assert _error(model, rng, "b", 2.5, frame) < 0.15 * scale  # carried to a task never practised
    assert _error(model, rng, "a", 0.0, frame) < 0.1 * scale


def test_in_the_wrong_frame_another_task_would_be_mispredicted():
    """The premise of the test above: on task b the object's and the world's frames disagree, so carrying a
    world-frame model of an object-frame control space there would be far off."""
    rng = np.random.default_rng(4)
    model = ForwardModel()
    _practise(model, rng, "a", 0.0, "object", 300)
    memory = model.memory[None]
    memory.errors[:] = [[1.0, 2.0, 2.0], [1.0, 1.0, 1.0], [100, 100, 100]]  # as if the world's had predicted best
    assert model.frame(None) == "world"
    scale = np.mean(np.linalg.norm(MAP @ STICK.T, axis=0))
    assert _error(model, rng, "b", 2.5, "object") > 0.5 * scale


def test_a_task_s_own_observations_count_beside_the_shared_ones():
    """Where two tasks' control spaces differ, each task's own observations set its prediction (the task is a
    feature of the fit, not ignored)."""
    rng = np.random.default_rng(5)
    model = ForwardModel()
    for task, sign in (("a", 1.0), ("b", -1.0)):
        for _ in range(200):
            u = STICK[rng.integers(len(STICK))]
            model.observe((None, task), rng.normal(0, 0.3, 7), u, np.r_[sign * MAP @ u, 0, 0, 0])
    for task, sign in (("a", 1.0), ("b", -1.0)):
        motion, _ = model.predict((None, task), np.zeros(7), STICK)
        assert np.allclose(motion[:, :3], sign * (MAP @ STICK.T).T, atol=0.01)


@pytest.mark.slow
def test_end_effector_control_is_predicted_in_the_world_s_frame():
    """A minute's practice with the QP end-effector controller on the Panda: in every mode the world's frame
    is the one the person's own held-out errors keep."""
    from lila_study.study import Method, Plan, _start, practice

    plan = Plan(scene="breakfast", robot=None, methods=(Method.parse("endeff"),), users=1, seed=0, max_s=10.0,
                user_config=(("practice_s", 60.0),), tasks=("pick-banana", "pick-cereal", "pour-coffee"))
    _start(plan)
    learned, where = practice(0, 0)
    assert set(where["practice_s_by_task"]) == set(plan.tasks)
    model = ForwardModel()
    model.load(learned)
    assert set(model.memory) == {"x-y", "z-roll", "pitch-yaw"}
    assert all(m.errors[2].min() >= 10 for m in model.memory.values())  # each frame judged, in every mode
    assert {mode: model.frame(mode) for mode in model.memory} == {mode: "world" for mode in model.memory}
