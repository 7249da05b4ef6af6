"""``lila inspect MODEL… --scene SCENE``: the control space of latent-action models, measured per task and phase
(and, for several, the spread between them)."""
from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from lila_core import ConfigError, LilaError
from lila_core.assemble import robot_and_scene
from lila_core.cli.common import EXIT_OK, load_plugins, print_json, scene_tasks
from lila_core.modelfolder import load_model, read_meta

from . import geometry, inspection
from .study import Method, prepare


def method_for(folder: Path) -> Method:
    """The controller that drives a model folder: lila when it is language-conditioned, nolang when not (their
    ``-tool`` kin for a decoder of the tool's motion)."""
    try:
        model = load_model(folder, where="MODEL")
    except ConfigError:
        raise
    except LilaError as exc:  # no model there, or one that cannot be read: the argument is wrong
        raise ConfigError(f"MODEL: {exc}") from None
    if model.latent_dim == 0:
        raise ConfigError(f"MODEL: {folder} is a policy (latent_dim 0): it has no stick input whose control space "
                          "could be measured")
    kinds = {"joint_velocity": "", "tool_twist": "-tool"}  # lila / nolang, or lila-tool / nolang-tool
    if model.action not in kinds:
        raise ConfigError(f"MODEL: {folder} decodes {model.action}, which no built-in latent-action controller drives")
    return Method(folder.name, ("lila" if model.conditioned else "nolang") + kinds[model.action], folder)


def run(args: argparse.Namespace) -> int:
    registry = load_plugins(report=False).registry
    if args.layouts < 1:
        raise ConfigError("--layouts: must be ≥ 1")
    if not args.every > 0:
        raise ConfigError("--every: must be > 0 seconds")
    if args.method and not args.study:
        raise ConfigError("--method: only with --study (the study's method whose states to measure)")
    if args.demos and args.study:
        raise ConfigError("--demos and --study: one at a time (their layouts come from different scene settings)")
    folders = [Path(m) for m in args.model]
    methods = [method_for(f) for f in folders]
    if len({str(f.resolve()) for f in folders}) != len(folders):
        raise ConfigError("MODEL: each model once")
    # demonstrations are laid out as they were recorded (their --set scene.…), a study's as it ran (its --set)
    setting, demos = inspection.demo_paths(Path(args.demos)) if args.demos else ({}, None)
    worlds = inspection.study_worlds(Path(args.study)) if args.study else {"robot": {}, "scene": setting}
    robot, scene, hz = robot_and_scene(registry, args.scene, args.robot, worlds["robot"], worlds["scene"])
    results = {}
    try:
        if scene is None:  # no scene named (an empty --scene)
            raise ConfigError("--scene: required")
        if not inspection.has_expert(scene):
            raise ConfigError(f"--scene {args.scene}: it has no scripted expert to follow")
        tasks = scene_tasks(scene, args.tasks)
        for folder, method in zip(folders, methods):
            prepared = prepare(registry, method, args.scene)
            study = inspection.study_paths(Path(args.study), args.method or method.label) if args.study else None
            result = inspection.inspect(robot, scene, prepared.controller, prepared.grounding, tasks, hz,
                                        args.layouts, study, args.every, demos, desc=f"inspect {folder}")
            if not any(result.values()):
                raise ConfigError(f"nothing to measure: no {'demonstration' if demos else 'episode'} of "
                                  f"{', '.join(tasks)} reached a state that needs a motion")
            coverage = geometry.stick_coverage(read_meta(folder))
            result["stick_coverage"] = None if coverage is None else {t: c for t, c in coverage.items() if t in tasks}
            results[str(folder)] = result
    finally:
        robot.close()
    many = len(results) > 1
    source = "study" if args.study else "demos" if demos else "expert"
    combined: dict[str, Any] = {"models": results, "spread": inspection.spread(results),
                                "ranking": inspection.rank(results, source)} if many else results[str(folders[0])]
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "inspect.json").write_text(json.dumps(combined, indent=2) + "\n")
        for k, (name, result) in enumerate(results.items()):
            inspection.picture(out / (f"inspect-{k}.png" if many else "inspect.png"), result,
                               f"control space of {name} ({methods[k].controller})")
    if args.json:
        print_json(combined)
    else:
        for name, result in results.items():
            print(f"{name}:\n{inspection.text(result)}" if many else inspection.text(result))
        if many:
            print(inspection.spread_text(combined["spread"]))
            print(inspection.ranking_text(combined["ranking"]))
    return EXIT_OK


def add(cli) -> None:  # type: ignore[no-untyped-def]
    p = cli.add_command(
        "inspect", help="measure a model's control space per task and phase",
        description="At states along each task (the scene's scripted expert on held-out layouts, and with --study "
                    "the states a study's operator reached), how much of the motion the task needs next the "
                    "model's stick can produce in 1 s (reach: 1 all of it, 0 none), how often no held input makes a "
                    "fifth of it (stuck), the input-to-tool map's smallest singular value, conditioning and "
                    "coverage of the needed direction, and the control space's geometry: reversibility, "
                    "consistency, scaling, alignment, linearity, and the stick's coverage of the training latents. "
                    "Several models: each, and the mean ± sd over them. See docs/lila.md.")
    p.add_argument("model", metavar="MODEL", nargs="+",
                   help="a latent-action model folder (driven by lila, nolang, lila-tool or nolang-tool, as it "
                        "decodes); several: each measured, and the mean ± sd over them (e.g. the seeds of one recipe)")
    p.add_argument("--scene", required=True, help="the scene whose tasks are followed (e.g. breakfast)")
    p.add_argument("--robot", help="robot (default: the scene's own)")
    p.add_argument("--tasks", default="all", help="all, or a comma-separated list of the scene's tasks")
    p.add_argument("--layouts", type=int, default=3, help="held-out layouts per task for the expert's path "
                                                          "(default 3)")
    p.add_argument("--every", type=float, default=inspection.EVERY_S, metavar="SECONDS",
                   help=f"one state measured per this much of each path (default {inspection.EVERY_S:g}; a study's "
                        "report uses 1)")
    p.add_argument("--demos", metavar="DIR", help="measure along these recorded demonstrations (`lila demos`) "
                                                  "instead of the expert's path followed without physics")
    p.add_argument("--study", metavar="DIR", help="also measure at the states of this study folder's episodes")
    p.add_argument("--method", metavar="LABEL", help="with --study: the method whose episodes to use (default: "
                                                     "the model folder's name)")
    p.add_argument("--out", metavar="DIR", help="write inspect.json and inspect.png here")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler=run)
