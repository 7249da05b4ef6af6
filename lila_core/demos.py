"""Scripted demonstrations: a scene's expert drives the robot through the safety filter at the control rate;
each demonstration is replayed from the same seed and kept only if both runs complete the task."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .clock import SimClock
from .datasets import Demo
from .inputs import InputFrame
from .robot import Command, RobotBackend
from .safety import SafetyConfig, SafetyFilter
from .scene import Scene


@dataclass
class Recording:
    demo: Demo
    commands: list[tuple[np.ndarray, bool]]
    completed: bool


def _runner(robot: RobotBackend, period: float):  # type: ignore[no-untyped-def]
    clock = SimClock()
    safety = SafetyFilter(SafetyConfig(), robot.limits(), period, clock.now)

    def step(command: Command, state, gripper: bool):  # type: ignore[no-untyped-def]
        clock.t += period
        safety.note_input(InputFrame(axes=()))
        safe = safety.filter(command, state).command.joint_velocity
        robot.apply(Command(joint_velocity=safe, gripper=gripper))
        robot.step(period)
        return safe, robot.state()
    return step


def record(robot: RobotBackend, scene: Scene, task: str, style: str, seed: int, control_hz: float,
           utterances: list[str], max_s: float = 60.0) -> Recording:
    period = 1.0 / control_hz
    state = robot.reset(seed)
    scene.reset(seed)
    scene.arrange(task)
    expert = scene.expert(robot, task, style, np.random.default_rng(seed))
    step = _runner(robot, period)
    qs, grips, commands, gripper = [state.q.copy()], [], [], False
    for _ in range(int(max_s * control_hz)):
        command = expert.act(state)
        if command is None:
            break
        if command.gripper is not None and command.gripper != gripper:
            gripper = command.gripper
            grips.append(len(qs) - 1)
        safe, state = step(command, state, gripper)
        qs.append(state.q.copy())
        commands.append((safe, gripper))
    completed = bool(scene.score(state, task).get("complete"))
    demo = Demo(task=task, q=np.asarray(qs), utterances=list(utterances), gripper=np.asarray(grips, dtype=np.int64),
                style=style)
    return Recording(demo, commands, completed)


def replays(robot: RobotBackend, scene: Scene, recording: Recording, seed: int, control_hz: float) -> bool:
    """Reset to the same seed and replay the recorded commands open loop: does the task still complete?"""
    period = 1.0 / control_hz
    state = robot.reset(seed)
    scene.reset(seed)
    scene.arrange(recording.demo.task)
    step = _runner(robot, period)
    for velocity, gripper in recording.commands:
        _, state = step(Command(joint_velocity=velocity), state, gripper)
    return bool(scene.score(state, recording.demo.task).get("complete"))
