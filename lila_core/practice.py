"""Practice before a session: a simulated person tries the method on the same scene, in worlds of its own.

A device that has a ``practice_s`` (simulated seconds) and a ``practising`` flag is run through the scene's
tasks in turn in a world of its own (robot, scene, controller: built once, reset with a new layout for every
attempt), in simulated time, until the time is used. What it learns stays in the device; the session's own world
is never touched. (A world that cannot be reset, a real arm, is never practised on: practice needs a simulator.) A study runs practice once per
person and method and hands what was learned to each episode (``experience`` / ``recall``).
"""
from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .controller import Controller
from .errors import LilaError
from .grounding import Grounding
from .inputs import InputDevice
from .loop import ControlLoop, LoopOptions
from .robot import RobotBackend
from .safety import SafetyConfig
from .scene import Scene
from .session import MemoryLog

log = logging.getLogger("lila.practice")

#: the longest one practice attempt runs before the next task is tried
ATTEMPT_S = 45.0


@dataclass
class World:
    robot: RobotBackend
    scene: Scene
    controller: Controller


def practise(device: InputDevice, make_world: Callable[[], World], grounding: Grounding | None, seed: int,
             safety: SafetyConfig | None = None) -> float:
    """Run ``device`` through practice attempts for its ``practice_s`` at the robot's own control rate, under the
    session's safety settings, on every task of the scene; returns the simulated seconds used."""
    budget = float(getattr(device, "practice_s", 0.0) or 0.0)
    if budget <= 0:
        return 0.0
    rng = np.random.default_rng([seed, 17])
    used, attempt, order = 0.0, 0, []
    world = make_world()
    if not getattr(world.robot, "can_teleport", True):
        world.robot.close()
        raise LilaError("practice needs a simulated robot (one that can be reset); this one cannot")
    device.practising = True  # type: ignore[attr-defined]
    loop_log = logging.getLogger("lila.loop")
    level = loop_log.level
    loop_log.setLevel(max(level, logging.WARNING))  # practice is not the session: its answers are not shown
    try:
        while used < budget - 1e-6:
            names = world.scene.tasks
            if not order:  # every task once, in a random order, then again
                order = [names[int(i)] for i in rng.permutation(len(names))]
            task = order.pop(0)
            request = None
            if getattr(world.controller, "needs_language", False) and grounding is not None:
                phrasings = world.scene.requests(task)
                request = phrasings[int(rng.integers(len(phrasings)))]
            options = LoopOptions(control_hz=world.robot.control_hz, fast=True, duration_s=min(ATTEMPT_S, budget - used),
                                  seed=int(rng.integers(2**31)), task=task, instruction=request,
                                  stop_on_complete=True, fixed_task=True, safety=safety or SafetyConfig())
            summary = ControlLoop(world.robot, device, world.controller, options, scene=world.scene,
                                  grounding=grounding, session_log=MemoryLog()).run()
            if summary["ended_by"] == "interrupted":  # Ctrl-C stops the practice, not just this attempt
                raise KeyboardInterrupt
            used += max(float(summary["duration_s"]), 1.0)
            log.debug("practice %d: %s, %.1f s, complete=%s", attempt, task, summary["duration_s"],
                      (summary.get("subtasks") or {}).get("complete"))
            attempt += 1
    finally:
        loop_log.setLevel(level)
        device.practising = False  # type: ignore[attr-defined]
        world.robot.close()
    return used
