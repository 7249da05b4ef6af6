"""Scripted demonstrations, recorded through the one control loop: a scene's expert is the controller, so its
commands pass the same safety filter at the same rate as a person's. Each demonstration is replayed open loop
from the same seed and kept only if both runs complete the task."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import lila_core
from lila_core import Command, Controller, Grounded, InputDevice, InputFrame, RobotBackend, RobotState, Scene
from lila_core.datasets import Demo
from lila_core.loop import ControlLoop, LoopOptions
from lila_core.scene import Expert
from lila_core.session import MemoryLog


class NoPerson(InputDevice):
    """Nobody at the stick: an empty frame every read, so the input is never stale."""

    def read(self) -> InputFrame:
        return InputFrame(axes=())


#: how long the arm is held still after the expert's last move, for what it placed or poured to come to rest
#: (the scene scores a success only once it has rested); the session ends earlier when the task scores complete
LINGER_S = 2.0


class ExpertController(Controller):
    """The scene's scripted expert as a controller; ``done`` once it has nothing left to do and the arm has been
    held still for ``LINGER_S``."""

    def __init__(self, scene: Scene, task: str, style: str, seed: int):
        self.scene, self.task, self.style, self.seed = scene, task, style, seed
        self.expert: Expert | None = None
        self.finished_at: float | None = None

    def setup(self, robot: RobotBackend) -> None:
        self.robot = robot

    def reset(self, state: RobotState) -> None:
        self.expert = self.scene.expert(self.robot, self.task, self.style, np.random.default_rng(self.seed))
        self.finished_at = None

    def act(self, state: RobotState, frame: InputFrame, grounded: Grounded | None) -> Command:
        assert self.expert is not None  # reset() made it: the loop resets a controller before it acts
        command = self.expert.act(state) if self.finished_at is None else None
        if command is not None:
            return command
        now = lila_core.now()
        self.finished_at = now if self.finished_at is None else self.finished_at
        return Command(joint_velocity=np.zeros(self.robot.dof), info={"done": now - self.finished_at >= LINGER_S})

    def preview(self, state: RobotState, frame: InputFrame, grounded: Grounded | None) -> Command:
        return Command(joint_velocity=np.zeros(self.robot.dof))


class PlaybackController(Controller):
    """Recorded (velocity, gripper) commands in order, then done."""

    def __init__(self, commands: list[tuple[np.ndarray, bool]]):
        self.commands = commands
        self.i = 0

    def reset(self, state: RobotState) -> None:
        self.i = 0

    def act(self, state: RobotState, frame: InputFrame, grounded: Grounded | None) -> Command:
        if self.i >= len(self.commands):
            return Command(joint_velocity=np.zeros(len(state.q)), info={"done": True})
        velocity, gripper = self.commands[self.i]
        self.i += 1
        return Command(joint_velocity=velocity, gripper=gripper)

    def preview(self, state: RobotState, frame: InputFrame, grounded: Grounded | None) -> Command:
        return Command(joint_velocity=np.zeros(len(state.q)))


@dataclass
class Recording:
    demo: Demo
    commands: list[tuple[np.ndarray, bool]]
    completed: bool


def _run(robot: RobotBackend, scene: Scene, controller: Controller, task: str, seed: int, control_hz: float,
         max_s: float, stop_on_complete: bool = True) -> tuple[list[dict], bool]:
    memory = MemoryLog()
    options = LoopOptions(control_hz=control_hz, fast=True, duration_s=max_s, seed=seed, task=task,
                          stop_on_complete=stop_on_complete)
    summary = ControlLoop(robot, NoPerson(), controller, options, scene=scene, session_log=memory).run()
    return memory.steps, bool((summary["subtasks"] or {}).get("complete"))


def record(robot: RobotBackend, scene: Scene, task: str, style: str, seed: int, control_hz: float,
           utterances: list[str], max_s: float = 60.0, whole: bool = False) -> Recording:
    """One demonstration: until the task scores complete, or with ``whole`` until the expert has done every
    waypoint (a pour turned upright again, the hand lifted away after a placing)."""
    steps, completed = _run(robot, scene, ExpertController(scene, task, style, seed), task, seed, control_hz, max_s,
                            stop_on_complete=not whole)
    qs = [np.asarray(s["q"], dtype=float) for s in steps] + [robot.state().q.copy()]
    grips = [i for i in range(len(steps)) if steps[i]["gripper"] != (steps[i - 1]["gripper"] if i else False)]
    commands = [(np.asarray(s["cmd_safe"], dtype=float), bool(s["gripper"])) for s in steps]
    demo = Demo(task=task, q=np.asarray(qs), utterances=list(utterances), gripper=np.asarray(grips, dtype=np.int64),
                style=style)
    return Recording(demo, commands, completed)


def replays(robot: RobotBackend, scene: Scene, recording: Recording, seed: int, control_hz: float) -> bool:
    """Reset to the same seed and replay the recorded commands open loop: does the task still complete?"""
    _, completed = _run(robot, scene, PlaybackController(recording.commands), recording.demo.task, seed, control_hz,
                        (len(recording.commands) + 2) / control_hz)
    return completed
