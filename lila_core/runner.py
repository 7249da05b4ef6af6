"""Assemble a validated setup into running components and run one session."""
from __future__ import annotations

import logging
import sys
from pathlib import Path

import yaml

from .errors import ConfigError, LilaError
from .loop import ControlLoop, LoopOptions
from .pictures import PictureRecorder
from .session import SessionLog, jsonable, session_dir
from .setups import Setup

log = logging.getLogger("lila.run")


def _build(section, what: str):  # type: ignore[no-untyped-def]
    try:
        return section.build()
    except (ConfigError, LilaError):
        raise
    except Exception as exc:
        raise LilaError(f"cannot start {what} {section.component.name!r}: {type(exc).__name__}: {exc}") from exc


def run_session(setup: Setup) -> tuple[dict, Path]:
    """Build robot, scene, input, controller and grounding, run the loop, and return (summary, session folder)."""
    robot = _build(setup.robot, "robot")
    try:
        scene = _build(setup.scene, "scene") if setup.scene else None
        if scene is not None:
            scene.setup(robot)
            task = setup.session.task
            if task is not None and task not in scene.tasks:
                raise ConfigError(f"session.task: unknown task {task!r} for scene {setup.scene.component.name!r};"
                                  f" available: {', '.join(scene.tasks)}")
        device = _build(setup.input, "input")
        controller = _build(setup.controller, "controller")
        grounding = _build(setup.grounding, "grounding") if setup.grounding else None
        folder = session_dir(setup.log.dir)
        (folder / "setup.yaml").write_text(yaml.safe_dump(jsonable(setup.data), sort_keys=False))
        s = setup.session
        console = s.console
        if console is None:  # a person at a terminal, with a device that does not read the terminal itself
            console = (not s.fast and grounding is not None and sys.stdin is not None and sys.stdin.isatty()
                       and not getattr(device, "reads_terminal", False))
        options = LoopOptions(control_hz=setup.robot.config.control_hz, fast=s.fast, steps=s.steps,
                              duration_s=s.duration_s, seed=s.seed, task=s.task, instruction=s.instruction,
                              stop_on_complete=s.stop_on_complete, console=console, safety=setup.safety)
        log.info("session folder %s", folder)
        if getattr(controller, "needs_language", False) and not s.instruction and not console:
            log.warning("controller %r needs an instruction: give --instruction TEXT, or type one with "
                        "--set session.console=true; the arm stays still until then", setup.controller.component.name)
        loop = ControlLoop(robot, device, controller, options, scene=scene, grounding=grounding,
                           session_log=SessionLog(folder))
        pictures = None
        if setup.log.pictures and callable(getattr(robot, "render", None)):
            pictures = PictureRecorder(robot, folder, setup.log.picture_every_s)
            loop.observers.append(pictures)
        summary = loop.run()
        if pictures is not None and (gif := pictures.finish()) is not None:
            log.info("pictures: %s and %d frames", gif, len(pictures.frames))
        return summary, folder
    finally:
        robot.close()
