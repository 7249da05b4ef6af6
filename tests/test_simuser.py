"""The oracle operator (``preset: oracle``, the labelled ceiling) on a point robot whose physics is a few lines:
it follows the task's phases, recovers from grasps that do not take, and the presets differ as documented."""
from __future__ import annotations

import numpy as np
import pytest
from lila_simuser.config import PRESETS, SimUserConfig
from lila_simuser.oracle import OracleUser as SimUser

from lila_core import Command, Controller, RobotLimits, RobotState, Subgoal, clock


class Point:
    """A robot that is its own end effector: q = (x, y, z), velocities = the input's axes × 0.2 m/s."""

    dof = 3

    def __init__(self):
        self.q = np.zeros(3)

    def state(self):
        return RobotState(q=self.q.copy(), dq=np.zeros(3), ee_pose=self.forward(self.q), gripper=0.04, t=0.0)

    def forward(self, q):
        return np.concatenate([np.asarray(q, dtype=float), [0.0, 0.0, 0.0, 1.0]])

    def limits(self):
        return RobotLimits(np.full(3, -5.0), np.full(3, 5.0), np.ones(3))


class Direct(Controller):
    input_axes = 3

    def preview(self, state, frame, grounded):
        return Command(joint_velocity=np.asarray(frame.axes, dtype=float) * 0.2)

    act = preview


class Table:
    """Reach the object, grasp it, lift it; ``takes`` says which grasp attempts hold the object."""

    tasks = ("lift",)

    def __init__(self, takes):
        self.takes, self.attempt, self.closed = takes, 0, False

    def subgoals(self, task):
        return [Subgoal("move", (0.3, 0.0, 0.0), None, 0.01), Subgoal("grasp", (0.3, 0.0, 0.0)),
                Subgoal("move", (0.3, 0.0, 0.15), None, 0.02)]

    def held(self, task):
        return self.closed and self.takes[min(self.attempt - 1, len(self.takes) - 1)]


class Context:
    def __init__(self, scene):
        self.robot, self.scene, self.controller = Point(), scene, Direct()
        self.task, self.grounded, self.gripper_closed, self.submitted = "lift", None, False, []

    def submit_instruction(self, text):
        self.submitted.append(text)


def run(takes, seconds=30.0, **config):
    scene = Table(takes)
    ctx = Context(scene)
    user = SimUser(SimUserConfig(preset="oracle", seed=1, axes=3, **config))
    user.attach(ctx)
    sim = clock.SimClock()
    presses = []
    with clock.use(sim):
        user.open()
        for k in range(int(seconds * 20)):
            sim.t = k * 0.05
            frame = user.read()
            if "gripper" in frame.events:
                ctx.gripper_closed = not ctx.gripper_closed
                scene.closed = ctx.gripper_closed
                scene.attempt += ctx.gripper_closed
                presses.append((round(sim.t, 2), ctx.gripper_closed))
            ctx.robot.q = ctx.robot.q + np.asarray(frame.axes) * 0.2 * 0.05
    return user, ctx, presses


def test_a_grasp_that_takes_is_lifted():
    user, ctx, presses = run([True])
    assert [closed for _, closed in presses] == [True] and user.phase == 3 and user.tries == 1
    assert abs(ctx.robot.q[2] - 0.15) < 0.03


def test_a_grasp_that_does_not_take_is_tried_again():
    user, ctx, presses = run([False, True])
    assert [closed for _, closed in presses] == [True, False, True]  # close, see it slip, open, close again
    assert user.tries == 2 and user.phase == 3 and abs(ctx.robot.q[2] - 0.15) < 0.03


def test_three_failed_grasps_and_the_user_gives_up():
    user, ctx, presses = run([False], seconds=60)
    assert sum(closed for _, closed in presses) == 3 and user.gave_up


def test_a_press_costs_a_reaction_time():
    user, ctx, presses = run([True], choice_s=1.0)
    arrived = presses[0][0]
    _, _, quick = run([True], choice_s=0.0)
    assert arrived - quick[0][0] == pytest.approx(1.0, abs=0.36)  # the same person, one second slower


def test_presets_differ_and_fields_override_them():
    novice, practised = SimUserConfig(preset="novice"), SimUserConfig()
    assert novice.noise > practised.noise and novice.interval_s[0] > practised.interval_s[0]
    assert novice.choice_s == PRESETS["novice"]["choice_s"]
    assert SimUserConfig(preset="novice", noise=0.01).noise == 0.01


def test_the_user_types_its_request_when_none_was_given():
    ctx = Context(Table([True]))
    user = SimUser(SimUserConfig(preset="oracle", request="lift it up", axes=3))
    user.attach(ctx)
    with clock.use(clock.SimClock()):
        user.open()
    assert ctx.submitted == ["lift it up"] and user.types_instructions


class Turntable(Point):
    """q = (x, y, z, yaw): a tool that turns about the vertical."""

    dof = 4

    def __init__(self):
        self.q = np.zeros(4)

    def forward(self, q):
        return np.array([q[0], q[1], q[2], 0.0, 0.0, np.sin(q[3] / 2), np.cos(q[3] / 2)])

    def limits(self):
        return RobotLimits(np.full(4, -5.0), np.full(4, 5.0), np.ones(4))


class Coupled(Controller):
    """A control space that turns the tool as it moves it: the first axis moves along x and turns 1 rad/s, the
    second only turns (a person or the oracle can push both to move without turning)."""

    input_axes = 2

    def preview(self, state, frame, grounded):
        a, b = frame.axes
        return Command(joint_velocity=np.array([0.2 * a, 0.0, 0.0, 1.0 * a + 1.0 * b]))

    act = preview


class Carry(Table):
    """Reach the object square, grasp it, carry it along x, keeping it square."""

    def subgoals(self, task):
        square = (0.0, 0.0, 0.0, 1.0)
        return [Subgoal("move", (0.3, 0.0, 0.0), square, 0.01), Subgoal("grasp", (0.3, 0.0, 0.0)),
                Subgoal("move", (0.6, 0.0, 0.0), square, 0.02)]


def test_the_oracle_keeps_what_it_carries_square():
    """While carrying, the orientation counts as it does lining up for the grasp (a held object turned about the
    vertical no longer fits where it goes): over the carry the coupled stick would turn the tool 1.5 rad."""
    scene = Carry([True])
    ctx = Context(scene)
    ctx.robot, ctx.controller = Turntable(), Coupled()
    user = SimUser(SimUserConfig(preset="oracle", seed=1, axes=2))
    user.attach(ctx)
    sim = clock.SimClock()
    with clock.use(sim):
        user.open()
        for k in range(20 * 30):
            sim.t = k * 0.05
            frame = user.read()
            if "gripper" in frame.events:
                ctx.gripper_closed = scene.closed = not ctx.gripper_closed
                scene.attempt += ctx.gripper_closed
            ctx.robot.q = ctx.robot.q + ctx.controller.act(None, frame, None).joint_velocity * 0.05
    assert user.phase == 3 and abs(ctx.robot.q[0] - 0.6) < 0.03
    assert abs(ctx.robot.q[3]) < 0.6  # within the lining-up slack (0.5 rad), not the 1.5 rad the carry turns
