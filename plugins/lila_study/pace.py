"""``lila pace MODEL… --scene SCENE --demos DIR``: every learned stick control at one full-deflection pace.

A latent-action decoder's speed is whatever its training data and stick map happen to give (the ``range`` map
reaches the latents' median radius, the paper's ``latent_scale`` their 95th percentile), so two models, or two
methods, can differ by several times in how fast a full push moves the hand, which a study then measures as a
difference between methods. The rule here is the same for every model: measure the median tool speed (weighted
twist, rotations at 0.1 m per rad, as everywhere in the inspection) commanded at full deflection (before the
safety filter) along held-out demonstrations, per task, take the median over tasks, and store the gain that
brings it to ``TARGET_M_S``, end-effector control's full-deflection speed (its ``linear_speed`` default), as
``pace`` in model.json.
Decoders apply it after their own conversion to rad/s; the controller's ``speed`` still multiplies on top.
"""
from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path

import numpy as np

from lila_core import ConfigError, LilaError, RobotState
from lila_core.assemble import robot_and_scene
from lila_core.cli.common import EXIT_OK, load_plugins, print_json, scene_tasks
from lila_core.modelfolder import pace_gain, read_meta, write_meta

from . import geometry, inspection
from .inspect_command import method_for
from .progress import JobsProgress
from .study import prepare

log = logging.getLogger("lila.pace")

TARGET_M_S = 0.15  # end-effector control's linear speed at full deflection (controllers/lila_placo_ee)
EVERY_S = 0.5
#: a re-measured speed this far from the target is corrected (the gain scaled by target / speed, and measured
#: again), up to ROUNDS measurements in all: a decoder through a QP (``lila-tool``) is not quite proportional to
#: its gain, its limits and singularity guard slowing the faster motion; still off after them, the model's
#: architecture does not apply ``pace``
TOLERANCE, ROUNDS = 0.02, 4


def speeds(robot, scene, controller, grounding, tasks: tuple[str, ...],  # type: ignore[no-untyped-def]
           demos: list[tuple[str, int, list]], hz: float, every_s: float = EVERY_S,
           desc: str = "pace") -> dict[str, float]:
    """Per task, the median over the demonstrations' states (one per ``every_s``) of the median probe
    direction's weighted tool speed at full deflection (m/s); ``desc`` names the model in the progress."""
    try:
        controller.setup(robot)
    except LilaError as exc:  # a model for another arm: the arguments do not fit together
        raise ConfigError(f"MODEL: {exc}") from None
    grounded = {t: inspection.grounded_for(grounding, scene, t) for t in tasks}
    probe = geometry.probe_inputs(max(1, controller.input_axes or 1))
    every = max(1, int(round(every_s * hz)))
    found: dict[str, list[float]] = {}
    jobs = [(t, seed, path) for t, seed, path in demos if t in tasks]
    shown = JobsProgress(len(jobs), desc, "demonstration", log)
    for task, seed, path in jobs:
        wide = robot.reset(seed).gripper
        for q, closed in path[::every]:
            state = RobotState(q=q, dq=np.zeros_like(q), ee_pose=robot.forward(q), gripper=0.0 if closed else wide,
                               t=0.0)
            full = np.linalg.norm(geometry.twists(robot, controller, grounded[task], state, probe)[:, -1], axis=-1)
            found.setdefault(task, []).append(float(np.median(full)))
        shown.update()
    shown.close()
    return {t: float(np.median(v)) for t, v in found.items()}


def run(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.target) and args.target > 0):
        raise ConfigError("--target: must be a finite speed > 0 m/s")
    registry = load_plugins(report=False).registry
    folders = [Path(m) for m in args.model]
    methods = [method_for(f) for f in folders]
    setting, demos = inspection.demo_paths(Path(args.demos))
    robot, scene, hz = robot_and_scene(registry, args.scene, args.robot, scene_config=setting)
    results = {}
    try:
        if scene is None:  # no scene named (an empty --scene)
            raise ConfigError("--scene: required")
        tasks = scene_tasks(scene, args.tasks)
        for folder, method in zip(folders, methods):
            meta = read_meta(folder)
            before = pace_gain(meta, folder / "model.json")
            prepared = prepare(registry, method, args.scene)
            measured = speeds(robot, scene, prepared.controller, prepared.grounding, tasks, demos, hz,
                              desc=f"pace {folder}")
            if not measured:
                raise ConfigError(f"--demos: no demonstration of {', '.join(tasks)} in {args.demos}")
            missing = [t for t in tasks if t not in measured]
            if missing:
                log.warning("%s: no demonstration of %s in %s: paced on %s only", folder,
                            ", ".join(missing), args.demos, ", ".join(measured))
            speed = float(np.median(list(measured.values())))
            gain = before * args.target / speed if speed > 0 else math.inf
            if not math.isfinite(gain):
                raise LilaError(f"{folder}: its stick moves the tool at no speed along the demonstrations")
            result = {"speed_m_s": speed, "by_task": measured, "gain_before": before, "gain": gain}
            if args.write:
                again = f"pace {folder} (measured again with the pace written)"
                result["gain"], result["speed_after_m_s"] = _write_checked(
                    registry, method, folder, meta, gain, args,
                    lambda p, again=again: speeds(robot, scene, p.controller, p.grounding, tasks, demos, hz,
                                                  desc=again))
            results[str(folder)] = result
    finally:
        robot.close()
    if args.json:
        print_json(results)
    else:
        for name, r in results.items():
            print(f"{name}: {r['speed_m_s']:.3f} m/s at full deflection with pace {r['gain_before']:.3f}; "
                  + (f"pace {r['gain']:.3f} gives {r['speed_after_m_s']:.3f} m/s (written)" if args.write else
                     f"pace {r['gain']:.3f} would give {args.target:g} m/s were the speed proportional to it"))
    return EXIT_OK


def _write_checked(registry, method, folder: Path, meta: dict, gain: float, args: argparse.Namespace,  # type: ignore[no-untyped-def]
                   measure) -> tuple[float, float]:
    """Write ``gain`` and measure the speed again with it, correcting the gain while the speed is off the target
    (up to ``ROUNDS`` measurements); (the gain written, the speed it gives). Still off, or any failure on the way
    (an interrupt included): the folder's model.json is put back as it was."""
    seen: list[float] = []  # the speed each measurement gave
    for measured in range(1, ROUNDS + 1):
        try:
            _write(folder, meta, gain, args)
            after = float(np.median(list(measure(prepare(registry, method, args.scene)).values())))
        except BaseException:
            _write(folder, meta, None, args)
            raise
        seen.append(after)
        if abs(after - args.target) <= TOLERANCE * args.target:
            log.info("%s: pace %.3f written (%.3f m/s at full deflection)", folder, gain, after)
            return gain, after
        if measured == ROUNDS or not after > 0:
            break
        log.info("%s: with pace %.3f its speed is %.3f m/s: corrected", folder, gain, after)
        gain *= args.target / after
    _write(folder, meta, None, args)
    moved = max(seen) - min(seen) > TOLERANCE * args.target  # other gains gave other speeds
    why = ("its speed did not come to the target in as many measurements" if moved else
           "its architecture does not apply model.json's pace")
    raise LilaError(f"{folder}: with pace {gain:.3f} its speed is {after:.3f} m/s, not {args.target:g} (measured "
                    f"{measured} times): {why} (the folder is left as it was)")


def _write(folder: Path, meta: dict, gain: float | None, args: argparse.Namespace) -> None:
    """model.json with ``pace`` set to ``gain`` (and how it was found), or, for None, as ``meta`` had it."""
    out = dict(meta)
    if gain is not None:
        out["pace"] = {"gain": gain, "target_m_s": args.target, "demos": Path(args.demos).name,
                       "rule": "median over tasks of the median full-deflection speed along the demonstrations"}
    write_meta(folder, out)


def add(cli) -> None:  # type: ignore[no-untyped-def]
    p = cli.add_command(
        "pace", help="set a latent-action model's full-deflection speed (model.json's pace)",
        description="Measure how fast a full push of the stick moves the tool along held-out demonstrations "
                    "(median over tasks of the median speed, rotations weighted 0.1 m per rad) and, with "
                    f"--write, store the gain that makes it --target (default {TARGET_M_S:g} m/s: end-effector "
                    "control's full-deflection speed), so every learned control is driven at one pace. The speed "
                    "depends on the demonstrations' tasks and style: pace along held-out demonstrations of every "
                    "task, recorded the way the model's own were (make models uses build/models/held-out). See "
                    "docs/lila.md, \"Pace\".")
    p.add_argument("model", metavar="MODEL", nargs="+",
                   help="latent-action model folders (lila, nolang, lila-tool or nolang-tool ones)")
    p.add_argument("--scene", required=True, help="the scene the demonstrations were recorded in (e.g. breakfast)")
    p.add_argument("--demos", required=True, metavar="DIR",
                   help="held-out demonstrations (`lila demos`; never the model's own training data)")
    p.add_argument("--robot", help="robot (default: the scene's own)")
    p.add_argument("--tasks", default="all", help="all, or a comma-separated list of the scene's tasks")
    p.add_argument("--target", type=float, default=TARGET_M_S, metavar="M_S",
                   help=f"the full-deflection speed to set (default {TARGET_M_S:g})")
    p.add_argument("--write", action="store_true", help="write the gain into each model.json (else: measure only)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler=run)
