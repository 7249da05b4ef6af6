"""Demonstrations a person records at the arm (``lila demos --input DEVICE``): on a real arm no scripted expert
exists, so a person does the task with a controller (the end-effector baseline by default) in a live session,
through the same loop and safety filter as ``lila-run``, and each stretch between resets becomes one
demonstration of ``--task`` with ``--instruction`` as its utterance.

The session folder is kept as it always is; the dataset is cut from its ``steps.jsonl``: the steps the session
drove itself (``auto``: homing, a scene's set-up) and the final ramp to rest are left out, and a stretch in which
the arm barely moved is not a demonstration.
"""
from __future__ import annotations

import argparse
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np

from lila_core import ConfigError, LilaError, setups
from lila_core.cli.common import load_plugins
from lila_core.datasets import Demo
from lila_core.jsonfile import read_object
from lila_core.robot import RobotConfig
from lila_core.runner import run_session
from lila_core.session import read_steps, session_dir

from .writer import DatasetWriter, gripper_toggles

log = logging.getLogger("lila.demos")

#: the controller a person demonstrates with unless told otherwise: it needs no model of the task
DEFAULT_CONTROLLER = "endeff"


@dataclass
class Stretch:
    """The steps between two resets: the joint positions the person drove the arm through, and the gripper."""

    q: np.ndarray
    gripper: np.ndarray  # the step indices at which the gripper toggled
    path: float  # joint-space path length (rad)
    records: list[dict]  # the steps themselves


def stretches(records: list[dict]) -> list[Stretch]:
    """Cut a session's steps into stretches at its resets, leaving out what the person did not drive."""
    groups: list[list[dict]] = [[]]
    for r in records:
        if "reset" in r and groups[-1]:
            groups.append([])
        if not r.get("auto") and not r.get("ramp") and r.get("q") is not None:
            groups[-1].append(r)
    out = []
    for group in groups:
        if len(group) < 2:
            continue
        q = np.asarray([r["q"] for r in group], dtype=float)
        out.append(Stretch(q=q, gripper=gripper_toggles([bool(r["gripper"]) for r in group]),
                           path=float(np.abs(np.diff(q, axis=0)).sum(axis=1).sum()), records=group))
    return out


def _setup(args: argparse.Namespace, registry) -> setups.Setup:  # type: ignore[no-untyped-def]
    data = setups.load_file(args.config) if args.config else {}
    over: list[tuple[list[str], object]] = []
    for flag, path in (("robot", "robot.type"), ("scene", "robot.scene"), ("input", "input.type"),
                       ("task", "session.task"), ("duration", "session.duration_s"), ("seed", "session.seed"),
                       ("log", "log.dir")):
        if getattr(args, flag, None) is not None:
            over.append((path.split("."), getattr(args, flag)))
    over.append((["controller", "type"], args.controller or DEFAULT_CONTROLLER))
    if args.instruction:
        over.append((["session", "instruction"], args.instruction))
    over.extend(setups.parse_override(s) for s in args.set)
    return setups.build(setups.apply_overrides(data, over), registry)


def record_person(args: argparse.Namespace) -> dict:
    """Run the person's session, then write its stretches to ``--out``; returns the report ``--json`` prints."""
    if not args.task:
        raise ConfigError("--task: required with --input (the name of what the person demonstrates, e.g. "
                          "pick-banana)")
    if not args.instruction:
        raise ConfigError("--instruction: required with --input (the words for the task, stored as the "
                          "demonstrations' utterance and trained on)")
    manager = load_plugins(report=False)
    setup = _setup(args, manager.registry)
    if setup.scene is not None and args.task not in (scene_tasks := _scene_tasks(setup)):
        raise ConfigError(f"--task: unknown task {args.task!r} for scene {setup.scene.component.name!r}; "
                          f"available: {', '.join(scene_tasks)}")
    out = Path(args.out)
    if (out / "index.json").is_file() and not args.resume:
        raise ConfigError(f"--out: {out} already holds a dataset; give --resume to add to it, or another folder")
    # the session's folder chosen now: a session that ends in an error (a robot lost) still leaves its steps, and
    # the person's demonstrations in them are kept before the error is said
    folder = session_dir(setup.log.dir)
    setup.log = setup.log.model_copy(update={"dir": folder})
    error: LilaError | None = None
    try:
        summary, folder = run_session(setup)
    except LilaError as exc:
        if not (folder / "steps.jsonl").is_file():
            if folder.is_dir() and not any(folder.iterdir()):
                folder.rmdir()  # a session that never started leaves no folder
            raise
        error, summary = exc, read_object(folder / "summary.json") if (folder / "summary.json").is_file() else {}
    joint_range = summary.get("joint_range")
    if args.resume and (out / "index.json").is_file() and joint_range:
        before = read_object(out / "index.json").get("joint_range")
        if before and not (np.allclose(before["q_min"], joint_range["q_min"])
                           and np.allclose(before["q_max"], joint_range["q_max"])):
            raise ConfigError(f"--resume: {out} holds demonstrations of an arm with other joint limits; record "
                              "this arm's into another folder")
    kept, skipped = [], 0
    for stretch in stretches(read_steps(folder)):
        if stretch.path < args.min_motion:
            skipped += 1
            log.info("a stretch of %d steps moved the joints %.2f rad in all (< --min-motion %g): not kept",
                     len(stretch.q), stretch.path, args.min_motion)
            continue
        kept.append(Demo(task=args.task, q=stretch.q, gripper=stretch.gripper, utterances=[args.instruction],
                         style="person"))
    total = 0
    if kept:  # nothing kept, nothing written: the folder stays free for the next try
        writer = DatasetWriter(out, float(cast(RobotConfig, setup.robot.config).control_hz), resume=args.resume,
                               joint_range=(joint_range["q_min"], joint_range["q_max"]) if joint_range else None)
        for demo in kept:
            writer.add(demo, session=str(folder))
        total = writer.count(args.task)
    kept_n = len(kept)
    log.info("%d demonstrations of %s kept from session %s (%d not: too little motion)", kept_n, args.task, folder,
             skipped)
    if error is not None:
        raise error
    if kept:
        log.info("train on them with `lila train --data %s`", args.out)
    return {"task": args.task, "kept": kept_n, "skipped": skipped, "total": total,
            "out": str(args.out), "session_dir": str(folder), "ended_by": summary.get("ended_by")}


def _scene_tasks(setup: setups.Setup) -> list[str]:
    scene = setup.scene.build()  # type: ignore[union-attr]
    return list(scene.tasks)

