"""A task asked for mid-session on the breakfast scene: the scene is set up for it with the arm held at rest
(never under a stale command, never outside the filter), and a pour after a pick completes.

The person is the scene's scripted expert, following whatever the loop grounded (real sbert grounding against
the bundled model's bank); the second instruction is typed through the session context, as a person's is.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from lila_sbert.grounding import SbertConfig, SbertGrounding

from lila_core import Command, Controller, InputDevice, InputFrame
from lila_core.assemble import robot_and_scene
from lila_core.loop import ControlLoop, LoopOptions
from lila_core.plugins import PluginManager
from lila_core.session import MemoryLog

pytestmark = pytest.mark.slow
BANK = Path(__file__).resolve().parents[1] / "robots" / "lila_panda_bullet" / "models" / "lila"
POUR = "pour the marbles into the coffee cup"


class FollowsTheInstruction(Controller):
    """The scene's expert for whatever task the loop grounded; done when the expert of ``last`` is."""

    def __init__(self, scene, last: str):  # type: ignore[no-untyped-def]
        self.scene, self.last = scene, last
        self.task: str | None = None
        self.expert = None
        self.finished: list[str] = []

    def setup(self, robot) -> None:  # type: ignore[no-untyped-def]
        self.robot = robot

    def act(self, state, frame, grounded) -> Command:  # type: ignore[no-untyped-def]
        if grounded is not None and grounded.accepted and grounded.task != self.task:
            self.task = grounded.task
            self.expert = self.scene.expert(self.robot, self.task, "il", np.random.default_rng(0))
        command = self.expert.act(state) if self.expert is not None else None
        if command is None:
            if self.task is not None and self.task not in self.finished:
                self.finished.append(self.task)
            return Command(joint_velocity=np.zeros(7), info={"done": self.task == self.last})
        return command

    def preview(self, state, frame, grounded) -> Command:  # type: ignore[no-untyped-def]
        return Command(joint_velocity=np.zeros(7))


class TypesLater(InputDevice):
    """Nobody at the stick; types ``text`` once ``when(step)`` holds."""

    def __init__(self, text: str, when):  # type: ignore[no-untyped-def]
        self.text, self.when, self.step, self.context = text, when, 0, None

    def attach(self, context) -> None:  # type: ignore[no-untyped-def]
        self.context = context

    def read(self) -> InputFrame:
        self.step += 1
        if self.when is not None and self.when(self.step):
            self.when = None
            self.context.submit_instruction(self.text)
        return InputFrame(axes=())


@pytest.fixture(scope="module")
def breakfast():
    robot, scene, hz = robot_and_scene(PluginManager().registry, "breakfast", None)
    yield robot, scene, hz, SbertGrounding(SbertConfig(bank=BANK))
    robot.close()


def _session(breakfast, device, controller, seconds: float) -> tuple[dict, list[dict]]:  # type: ignore[no-untyped-def]
    robot, scene, hz, grounding = breakfast
    memory = MemoryLog()
    options = LoopOptions(control_hz=hz, fast=True, duration_s=seconds, seed=0,
                          instruction="put the banana in the basket")
    summary = ControlLoop(robot, device, controller, options, scene=scene, grounding=grounding,
                          session_log=memory).run()
    return summary, memory.steps


def test_a_pour_after_a_pick_completes(breakfast):
    scene = breakfast[1]
    controller = FollowsTheInstruction(scene, last="pour-coffee")
    device = TypesLater(POUR, lambda step: "pick-banana" in controller.finished)
    summary, steps = _session(breakfast, device, controller, 90.0)
    assert controller.finished == ["pick-banana", "pour-coffee"], summary
    assert summary["task"] == "pour-coffee" and summary["subtasks"]["complete"], summary
    assert scene._inside(scene.position("banana"), "basket")  # the banana stayed in the basket
    switch = next(i for i, s in enumerate(steps) if s["task"] == "pour-coffee")
    assert not np.any(steps[switch - 1]["cmd_safe"])  # set up at rest


def test_a_pour_asked_for_while_the_arm_moves_waits_for_rest(breakfast):
    scene = breakfast[1]
    controller = FollowsTheInstruction(scene, last="pour-coffee")
    summary, steps = _session(breakfast, TypesLater(POUR, lambda step: step == 40), controller, 8.0)
    asked = next(i for i, s in enumerate(steps) if s["instruction"] == POUR)
    switch = next(i for i, s in enumerate(steps) if s["task"] == "pour-coffee")
    assert np.abs(steps[asked]["cmd_safe"]).max() > 0.05  # the expert was moving the arm when it was asked
    assert switch > asked + 1 and not np.any(steps[switch - 1]["cmd_safe"])  # ramped to rest first
    assert not any("controller_fault" in s["safety"] for s in steps)  # the set-up's physics is not the controller's
    dt = 1.0 / breakfast[2]
    accel = 5.0 * dt + 1e-9
    around = steps[asked - 5:switch + 5]  # later, the grasp's own contact physics moves the arm a little
    for before, after in zip(around, around[1:]):
        moved = np.abs(np.asarray(after["q"]) - np.asarray(before["q"]))
        speed = np.maximum(np.abs(before["cmd_safe"]), np.abs(after["cmd_safe"]))
        assert np.all(moved <= speed * dt + 2e-3), (before["t"], moved.max())  # nothing moved it but commands
        assert np.abs(np.asarray(after["cmd_safe"]) - before["cmd_safe"]).max() <= accel
    assert scene.marble_ids  # the pour's set-up happened (its marbles are in the cup)
