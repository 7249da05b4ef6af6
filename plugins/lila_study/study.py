"""Simulated-user studies: every method × user × task is one episode of the real control loop.

Each episode runs in simulated time with the ``sim-user`` input, ends when the scene scores the task complete or
after ``max_s``, and yields the subtasks achieved, the time taken and the jerk of the inputs and of the end
effector. A language-conditioned method gets the user's typed request, grounded against the model's bank.
"""
from __future__ import annotations

import logging
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from lila_core import ConfigError
from lila_core.loop import ControlLoop, LoopOptions
from lila_core.plugins import Registry
from lila_core.session import MemoryLog
from lila_core.setups import build_section

from .metrics import mean_jerk

log = logging.getLogger("lila.study")


@dataclass
class Method:
    label: str
    controller: str
    model: Path | None = None

    @classmethod
    def parse(cls, text: str) -> "Method":
        """``[LABEL:]CONTROLLER[=MODEL_DIR]``."""
        label, sep, rest = text.partition(":")
        if not sep:
            label, rest = "", text
        controller, eq, model = rest.partition("=")
        if not controller:
            raise ConfigError(f"--method {text!r}: expected [LABEL:]CONTROLLER[=MODEL_DIR]")
        return cls(label or controller, controller, Path(model) if eq else None)


@dataclass
class Episode:
    method: str
    user: int
    task: str
    request: str | None
    tries: int  # how many requests the user typed before one grounded to the intended task (0: no language)
    subtasks: dict[str, bool]
    time_s: float
    jerk_input: float
    jerk_ee: float
    accepted: bool | None
    trajectory: np.ndarray = field(repr=False)

    def as_json(self) -> dict:
        return {k: v for k, v in vars(self).items() if k != "trajectory"}


@dataclass
class Prepared:
    """A method's controller and (for language-conditioned ones) grounding, built once for a whole study."""

    method: Method
    controller: object
    grounding: object | None


def prepare(registry: Registry, method: Method) -> Prepared:
    raw = {"type": method.controller}
    if method.model is not None:
        raw["model"] = str(method.model)
    controller = build_section(registry, f"--method {method.label}", "controllers", raw).build()
    grounding = None
    if getattr(controller, "needs_language", False):
        if registry.find("groundings", "sbert") is None:
            raise ConfigError(f"--method {method.label}: needs a grounding, and sbert is not installed")
        grounding = build_section(registry, "grounding", "groundings",
                                  {"type": "sbert", "bank": str(method.model)}).build()
    return Prepared(method, controller, grounding)


def _type_request(grounding, phrasings: list[str], task: str, rng: np.random.Generator,  # type: ignore[no-untyped-def]
                  max_tries: int = 3) -> tuple[str, int]:
    """Type a request; like a person reading the retrieved exemplar on the console, rephrase when it was
    refused or grounded to another task (up to ``max_tries`` requests)."""
    order = rng.permutation(len(phrasings))
    request = phrasings[int(order[0])]
    for tries, i in enumerate(order[:max_tries], 1):
        request = phrasings[int(i)]
        result = grounding.ground(request)
        if result.accepted and result.task == task:
            return request, tries
    return request, min(max_tries, len(phrasings))


def run_study(registry: Registry, robot, scene, control_hz: float, methods: list[Prepared], users: int,  # type: ignore[no-untyped-def]
              seed: int, max_s: float, user_config: dict | None = None) -> list[Episode]:
    episodes: list[Episode] = []
    total = len(methods) * users * len(scene.tasks)
    bar = tqdm(total=total, desc="episodes", unit="ep", file=sys.stderr, disable=not sys.stderr.isatty())
    for prepared in methods:
        method, controller, grounding = prepared.method, prepared.controller, prepared.grounding
        for user in range(users):
            rng = np.random.default_rng([seed, user])
            for t, task in enumerate(scene.tasks):
                request, tries = None, 0
                if grounding is not None:
                    request, tries = _type_request(grounding, scene.requests(task), task, rng)
                ep_seed = int(rng.integers(2**31))
                device = build_section(registry, "input", "inputs",
                                       {"type": "sim-user", "seed": ep_seed, **(user_config or {})}).build()
                options = LoopOptions(control_hz=control_hz, fast=True, duration_s=max_s, seed=ep_seed, task=task,
                                      instruction=request, stop_on_complete=True)
                memory = MemoryLog()
                loop = ControlLoop(robot, device, controller, options, scene=scene, grounding=grounding,
                                   session_log=memory)
                summary = loop.run()
                steps = memory.steps
                axes = np.array([s["axes"] if s["axes"] else [0.0] for s in steps], dtype=float)
                ee = np.array([s["ee"] for s in steps], dtype=float)
                period = 1.0 / control_hz
                accepted = None if loop.grounded is None else bool(loop.grounded.accepted)
                if loop.grounded is not None and not loop.grounded.accepted:
                    log.info("%s user %d: %r was refused", method.label, user, request)
                episodes.append(Episode(method.label, user, task, request, tries,
                                        {k: bool(summary["subtasks"].get(k)) if summary["subtasks"] else False
                                         for k in scene.subtasks},
                                        summary["duration_s"], mean_jerk(axes, period, 2), mean_jerk(ee, period, 3),
                                        accepted, ee))
                bar.update(1)
    bar.close()
    return episodes


def aggregate(episodes: list[Episode], subtasks: tuple[str, ...]) -> dict:
    out: dict[str, dict] = {}
    for label in dict.fromkeys(e.method for e in episodes):
        mine = [e for e in episodes if e.method == label]
        done = [e.time_s for e in mine if e.subtasks.get("complete")]
        out[label] = {
            "subtasks": {s: float(np.mean([e.subtasks[s] for e in mine])) for s in subtasks},
            "time_s": float(np.mean(done)) if done else None,
            "jerk_input": float(np.mean([e.jerk_input for e in mine])),
            "jerk_ee": float(np.mean([e.jerk_ee for e in mine])),
            "episodes": len(mine),
            "requests_per_episode": float(np.mean([e.tries for e in mine])),
            "per_task": {t: float(np.mean([e.subtasks.get("complete", False) for e in mine if e.task == t]))
                         for t in dict.fromkeys(e.task for e in mine)},
        }
    return {"methods": out}
