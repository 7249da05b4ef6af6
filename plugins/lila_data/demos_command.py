"""``lila demos``: verified scripted demonstrations of a scene's tasks, written as a dataset."""
from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from tqdm import tqdm

from lila_core import ConfigError
from lila_core import annotations as ann
from lila_core.assemble import robot_and_scene
from lila_core.cli.common import EXIT_OK, load_plugins, print_json
from lila_core.datasets import Dataset

from .demos import record, replays

log = logging.getLogger("lila.demos")


def _utterances(scene, tasks: list[str], path: str | None) -> dict[str, list[str]]:  # type: ignore[no-untyped-def]
    if path is None:
        try:
            return {t: scene.annotations(t) for t in tasks}
        except NotImplementedError as exc:
            raise ConfigError(f"--annotations: required ({exc})") from None
    rows = ann.read(Path(path))
    out = {t: [r.utterance for r in rows if r.task == t] for t in tasks}
    missing = [t for t, u in out.items() if not u]
    if missing:
        raise ConfigError(f"--annotations: no utterances for task(s) {', '.join(missing)} in {path}")
    return out


def demos(args: argparse.Namespace) -> int:
    registry = load_plugins(report=False).registry
    if args.out is None:
        raise ConfigError("--out: required (the dataset folder to write)")
    robot, scene, hz = robot_and_scene(registry, args.scene, args.robot)
    try:
        tasks = list(scene.tasks) if args.tasks == "all" else [t.strip() for t in args.tasks.split(",")]
        unknown = [t for t in tasks if t not in scene.tasks]
        if unknown:
            raise ConfigError(f"--tasks: unknown task(s) {', '.join(unknown)}; available: {', '.join(scene.tasks)}")
        utterances = _utterances(scene, tasks, args.annotations)
        kept, report = [], {}
        bar = tqdm(total=args.per_task * len(tasks), desc="demonstrations", unit="demo", file=sys.stderr,
                   disable=not sys.stderr.isatty())
        for ti, task in enumerate(tasks):
            attempted = n = 0
            while n < args.per_task and attempted < args.per_task * args.max_attempts:
                seed = args.seed * 100_003 + ti * 10_007 + attempted
                attempted += 1
                rec = record(robot, scene, task, args.style, seed, hz, utterances[task], args.max_seconds)
                if rec.completed and replays(robot, scene, rec, seed, hz):
                    kept.append(rec.demo)
                    n += 1
                    bar.update(1)
            report[task] = {"kept": n, "attempted": attempted}
            log.info("%s: kept %d of %d attempts", task, n, attempted)
        bar.close()
    finally:
        robot.close()
    if not kept:
        raise ConfigError("no demonstration completed its task; nothing written")
    out = Dataset(demos=kept, data_hz=hz).save(Path(args.out))
    if args.json:
        print_json({"tasks": report, "out": str(out), "style": args.style})
    return EXIT_OK


def add(cli) -> None:  # type: ignore[no-untyped-def]
    p = cli.add_command("demos", help="record verified scripted demonstrations of a scene's tasks",
                        description="A scene's scripted expert drives the robot at the control rate through the "
                                    "safety filter; each demonstration is replayed from its seed and kept only if "
                                    "it completes the task. Writes a dataset folder.")
    p.add_argument("--scene", required=True)
    p.add_argument("--robot", help="robot (default: the scene's own)")
    p.add_argument("--tasks", default="all", help="all, or a comma-separated list")
    p.add_argument("--style", choices=["lila", "il"], default="lila",
                   help="lila: with back-and-forth segments; il: pure forward demonstrations")
    p.add_argument("--per-task", type=int, default=10, metavar="N")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--annotations", metavar="FILE", help="utterances: JSON lines or the release's text format")
    p.add_argument("--max-attempts", type=int, default=3, help="attempts per wanted demonstration")
    p.add_argument("--max-seconds", type=float, default=60.0, help="longest demonstration")
    p.add_argument("--out", metavar="DIR")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler=demos)
