"""The control space's geometry (lila inspect's reversibility, scaling, alignment, consistency, linearity), checked
on controllers whose geometry is known by construction, on the real simulated Panda's Jacobian."""
from __future__ import annotations

import math

import numpy as np
import pytest
from lila_study import geometry
from lila_study.inspection import expert_path, measure_path

from lila_core import Command, Controller
from lila_core.assemble import robot_and_scene
from lila_core.plugins import registry


class Mapped(Controller):
    """The stick (u, v) turned into a tool twist by ``rule`` and into joint velocities by the Jacobian's
    pseudo-inverse."""

    input_axes = 2
    mode = None

    def __init__(self, robot, rule):
        self.robot, self.rule = robot, rule

    def reset(self, state):
        pass

    def preview(self, state, frame, grounded):
        twist = self.rule(np.asarray(frame.axes[:2], dtype=float), state)
        return Command(joint_velocity=np.linalg.pinv(self.robot.jacobian(state.q)) @ twist)

    act = preview

    def preview_each(self, states, frames, grounded):
        return [self.preview(s, f, grounded) for s, f in zip(states, frames)]


def planar(u, state):  # the end-effector's x and y, linear: the ideal control space
    return 0.15 * np.array([u[0], u[1], 0.0, 0.0, 0.0, 0.0])


def folded(u, state):  # both ways of each axis move the tool the same way: nothing undoes a motion
    return 0.15 * np.array([abs(u[0]), abs(u[1]), 0.0, 0.0, 0.0, 0.0])


def saturating(u, state):  # full speed at any deflection past 0.3: no finer control further out
    n = float(np.linalg.norm(u))
    return np.zeros(6) if n < 1e-9 else 0.15 * np.array([*(u / n * min(1.0, n / 0.3)), 0.0, 0.0, 0.0, 0.0])


def swirling(u, state):  # the stick's frame turns with the hand's height: the same input, another motion
    a = 20.0 * float(state.ee_pose[2])  # rad per m
    c, s = math.cos(a), math.sin(a)
    return 0.15 * np.array([c * u[0] - s * u[1], s * u[0] + c * u[1], 0.0, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def panda():
    robot, scene, hz = robot_and_scene(registry(), "breakfast", None)
    yield robot, scene, hz
    robot.close()


def _along(panda, rule, task="pick-banana"):
    robot, scene, hz = panda
    path = expert_path(robot, scene, task, 3, hz)
    measured = measure_path(robot, scene, Mapped(robot, rule), None, task, 3, path, hz)
    return geometry.summary([m.shape for m in measured])


def test_the_ideal_stick_is_reversible_scaled_consistent_and_linear(panda):
    g = _along(panda, planar)
    assert g["reversibility"] == pytest.approx(-1.0, abs=1e-3)
    assert g["scaling"] == 1.0
    assert g["consistency"] == pytest.approx(1.0, abs=1e-3) and g["linearity"] == pytest.approx(1.0, abs=1e-3)
    # the banana's path moves in height too, which this stick cannot: some direction points part of the way
    assert 0.2 < g["alignment"] < 1.0


def test_a_folded_stick_is_not_reversible(panda):
    g = _along(panda, folded)
    assert g["reversibility"] > 0.5  # u and -u move the tool alike
    assert g["linearity"] < 0.5  # no linear rule describes |u|


def test_a_saturating_stick_does_not_scale(panda):
    g = _along(panda, saturating)
    assert g["reversibility"] == pytest.approx(-1.0, abs=1e-3) and g["scaling"] == 0.0


def test_a_stick_whose_frame_turns_with_the_arm_is_not_consistent(panda):
    ideal, swirl = _along(panda, planar), _along(panda, swirling)
    assert swirl["reversibility"] == pytest.approx(-1.0, abs=1e-3)  # each state on its own is a fine map
    assert swirl["consistency"] < ideal["consistency"] - 0.2
    assert swirl["linearity"] < ideal["linearity"] - 0.3
    assert swirl["alignment_turn_deg"] > ideal["alignment_turn_deg"] + 20  # the best direction wanders


def narrow(u, state):  # the stick's y moves the tool a fifth as fast as its x, along the same line
    return 0.15 * np.array([u[0] + 0.2 * u[1], 0.0, 0.0, 0.0, 0.0, 0.0])


def slanted(u, state):  # the stick's y is slow, but a direction of its own
    return 0.15 * np.array([u[0], 0.25 * u[1], 0.0, 0.0, 0.0, 0.0])


def test_span_and_evenness_say_how_much_of_the_stick_a_person_can_steer_with(panda):
    ideal, line, slow = _along(panda, planar), _along(panda, narrow), _along(panda, slanted)
    assert ideal["span"] == pytest.approx(1.0, abs=1e-3) and ideal["evenness"] == pytest.approx(1.0, abs=1e-3)
    assert ideal["speed"] == pytest.approx(0.15, rel=1e-3)  # the full push's pace, m/s
    assert line["span"] == pytest.approx(0.0, abs=1e-3)  # every input moves the tool along one line
    assert slow["span"] == pytest.approx(0.25, abs=1e-3) and slow["evenness"] == pytest.approx(0.25, abs=1e-3)
    assert line["reversibility"] == pytest.approx(-1.0, abs=1e-3)  # the other numbers cannot see either


def test_the_probe_covers_the_stick_and_one_axis_both_ways():
    two, one = geometry.probe_inputs(2), geometry.probe_inputs(1)
    assert two.shape == (geometry.DIRECTIONS, len(geometry.MAGNITUDES), 2) and one.shape == (2, 5, 1)
    assert np.allclose(np.linalg.norm(two[:, -1], axis=1), 1.0)
    assert np.allclose(two[: geometry.DIRECTIONS // 2], -two[geometry.DIRECTIONS // 2:])  # opposite pairs
