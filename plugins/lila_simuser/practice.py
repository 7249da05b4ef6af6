"""How the simulated person practises before a session: it tries the method on the same scene, in worlds of its
own.

The person is run through the tasks the session will ask, the time shared equally among them (the same for every
method), in a world of its own (robot, scene, controller: built once, reset with a new layout for every attempt),
in simulated time, until the time is used. What it learns stays in the person; the session's own world is never
touched. (A world that cannot be reset, a real arm, is never practised on: practice needs a simulator.) A study
runs practice once per person and method and hands what was learned to each episode (``experience`` /
``recall``). The core builds the worlds and calls ``InputDevice.practise``; this is the person's side of it.
"""
from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from lila_core import Grounding, InputDevice, LilaError
from lila_core.loop import ControlLoop, LoopOptions
from lila_core.practice import Practice, World
from lila_core.safety import SafetyConfig
from lila_core.session import MemoryLog

if TYPE_CHECKING:
    from .person import SimPerson

log = logging.getLogger("lila.practice")

#: the longest one practice attempt runs before the next task is tried
ATTEMPT_S = 45.0
#: a task's share left shorter than this is not worth another attempt
LEAST_S = 0.5


def practise(device: SimPerson, make_world: Callable[[], World], grounding: Grounding | None, seed: int,
             safety: SafetyConfig | None = None, tasks: Sequence[str] | None = None) -> Practice:
    """Run ``device`` through practice attempts for its ``practice_s`` at the robot's own control rate, under the
    session's safety settings. The time is shared equally among ``tasks`` (the ones the session will ask; default:
    every task of the scene), whatever the method: rounds over the tasks in a random order, each attempt at most
    ``ATTEMPT_S`` and never beyond its task's share, until every share is used."""
    budget = float(device.practice_s or 0.0)
    if budget <= 0:
        return Practice()
    rng = np.random.default_rng([seed, 17])
    world = make_world()
    if not world.robot.can_teleport:
        world.robot.close()
        raise LilaError("practice needs a simulated robot (one that can be reset); this one cannot")
    names = list(dict.fromkeys(tasks)) if tasks else list(world.scene.tasks)
    unknown = [t for t in names if t not in world.scene.tasks]
    if unknown:
        world.robot.close()
        raise LilaError(f"practice: no task {', '.join(unknown)} in this scene")
    order = [names[int(i)] for i in rng.permutation(len(names))]
    left = {t: budget / len(names) for t in order}
    done = Practice(order=order, by_task={t: 0.0 for t in order})
    device.practising = True
    loop_log = logging.getLogger("lila.loop")
    level = loop_log.level
    loop_log.setLevel(max(level, logging.WARNING))  # practice is not the session: its answers are not shown
    try:
        while any(s >= LEAST_S for s in left.values()):
            for task in order:
                if left[task] < LEAST_S:
                    continue
                used = _attempt(device, world, grounding, rng, safety, task, min(ATTEMPT_S, left[task]))
                left[task] -= used
                done.by_task[task] += used
                done.used_s += used
    finally:
        loop_log.setLevel(level)
        device.practising = False
        world.robot.close()
    return done


def _attempt(device: InputDevice, world: World, grounding: Grounding | None, rng: np.random.Generator,
             safety: SafetyConfig | None, task: str, duration_s: float) -> float:
    """One practice attempt at ``task``; the simulated seconds it used (at least one)."""
    # the layout's seed first, the phrasing from a generator of its own: every method practises on the same
    # layouts, with language or without
    seed = int(rng.integers(2**31))
    request = None
    if world.controller.needs_language and grounding is not None:
        phrasings = world.scene.requests(task)
        request = phrasings[int(np.random.default_rng([seed, 5]).integers(len(phrasings)))]
    options = LoopOptions(control_hz=world.robot.control_hz, fast=True, duration_s=duration_s,
                          seed=seed, task=task, instruction=request,
                          stop_on_complete=True, fixed_task=True, safety=safety or SafetyConfig())
    summary = ControlLoop(world.robot, device, world.controller, options, scene=world.scene,
                          grounding=grounding, session_log=MemoryLog()).run()
    if summary["ended_by"] == "interrupted":  # Ctrl-C stops the practice, not just this attempt
        raise KeyboardInterrupt
    log.debug("practice: %s, %.1f s, complete=%s", task, summary["duration_s"],
              (summary.get("subtasks") or {}).get("complete"))
    return min(duration_s, max(float(summary["duration_s"]), 1.0))
