"""``lila demos``: verified scripted demonstrations of a scene's tasks, written as they are recorded.

Attempts run in a pool of worker processes (each with its own robot and scene); every kept demonstration is on
disk the moment it is verified, so an interrupted run keeps its work and ``--resume`` carries on from it.
"""
from __future__ import annotations

import argparse
import logging
import os
import sys
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path

from tqdm import tqdm

from lila_core import ConfigError
from lila_core import annotations as ann
from lila_core.assemble import robot_and_scene, world_settings
from lila_core.cli.common import EXIT_OK, EXIT_RUNTIME, load_plugins, print_json, scene_tasks

from .demos import record, replays
from .person_demos import DEFAULT_CONTROLLER, record_person
from .writer import DatasetWriter

log = logging.getLogger("lila.demos")
_worker: dict = {}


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


def _start_worker(scene: str, robot: str | None, configs: dict[str, dict]) -> None:
    _worker.update(registry=load_plugins(report=False).registry, scene=scene, robot=robot, configs=configs)


def _attempt(task: str, style: str, seed: int, utterances: list[str], max_s: float,  # type: ignore[no-untyped-def]
             whole: bool = False):
    """One recorded and replay-verified demonstration, or None (in a worker process). A pure function of
    (task, style, seed): each attempt builds its world afresh, so what a worker recorded before cannot change
    it and ``make models`` repeats."""
    configs = _worker["configs"]
    robot, scene, hz = robot_and_scene(_worker["registry"], _worker["scene"], _worker["robot"], configs["robot"],
                                       configs["scene"])
    try:
        assert scene is not None  # the worker's scene is the one demos() built (and checked) before starting it
        rec = record(robot, scene, task, style, seed, hz, utterances, max_s, whole)
        if rec.completed and replays(robot, scene, rec, seed, hz):
            return rec.demo
        return None
    finally:
        robot.close()


def demos(args: argparse.Namespace) -> int:
    if args.out is None:
        raise ConfigError("--out: required (the dataset folder to write)")
    if args.input is not None:  # a person at the arm, not a scripted expert
        report = record_person(args)
        if args.json:
            print_json(report)
        return EXIT_OK if report["kept"] else EXIT_RUNTIME
    for flag in ("controller", "task", "instruction", "config", "duration", "log"):
        if getattr(args, flag) is not None:
            raise ConfigError(f"--{flag}: only with --input (a person's demonstrations)")
    if args.scene is None:
        raise ConfigError("--scene: required (whose scripted expert records), or --input DEVICE for a person's "
                          "demonstrations")
    registry = load_plugins(report=False).registry
    if args.per_task < 1 or args.workers is not None and args.workers < 1:
        raise ConfigError("--per-task and --workers must be ≥ 1")
    configs = world_settings(args.set)
    robot, scene, hz = robot_and_scene(registry, args.scene, args.robot, configs["robot"], configs["scene"])
    try:
        if scene is None:  # no scene named (an empty --scene)
            raise ConfigError("--scene: required")
        tasks = list(scene_tasks(scene, args.tasks))
        utterances = _utterances(scene, tasks, args.annotations)
        limits = robot.limits()
    finally:
        robot.close()
    joint_range = ([float(x) for x in limits.q_min], [float(x) for x in limits.q_max])
    writer = DatasetWriter(Path(args.out), hz, resume=args.resume, joint_range=joint_range)
    attempted = {t: int(writer.progress.get(t, {}).get("attempted", 0)) for t in tasks}
    wanted = {t: max(0, args.per_task - writer.count(t)) for t in tasks}
    limit = {t: attempted[t] + wanted[t] * args.max_attempts for t in tasks}
    bar = tqdm(total=sum(wanted.values()), desc="demonstrations", unit="demo", file=sys.stderr,
               disable=not sys.stderr.isatty() or args.quiet, dynamic_ncols=True)
    kept = {t: 0 for t in tasks}
    workers = args.workers or max(1, min(os.cpu_count() or 1, len(tasks)))
    running: dict[Future, tuple[str, int]] = {}

    def next_job() -> tuple[str, int] | None:
        open_tasks = [t for t in tasks if kept[t] + sum(1 for v in running.values() if v[0] == t) < wanted[t]
                      and attempted[t] < limit[t]]
        if not open_tasks:
            return None
        task = min(open_tasks, key=lambda t: kept[t] / max(1, wanted[t]))
        seed = (args.seed or 0) * 100_003 + scene.tasks.index(task) * 10_007 + attempted[task]
        attempted[task] += 1
        return task, seed

    # how each demonstration was made, beside its seed: enough to record it again (lila_data.provenance)
    recording = {"until": args.until, **{k: v for k, v in configs.items() if v}}
    pool = ProcessPoolExecutor(workers, initializer=_start_worker, initargs=(args.scene, args.robot, configs))
    try:
        while True:
            while len(running) < workers and (job := next_job()) is not None:
                task, seed = job
                running[pool.submit(_attempt, task, args.style, seed, utterances[task], args.max_seconds,
                                    args.until == "done")] = job
            if not running:
                break
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                task, seed = running.pop(future)
                demo = future.result()
                writer.progress[task] = {"attempted": max(int(writer.progress.get(task, {}).get("attempted", 0)),
                                                          attempted[task])}
                if demo is not None and kept[task] < wanted[task]:
                    kept[task] += 1
                    writer.add(demo, seed=seed, recording=recording)
                    bar.update(1)
                    bar.set_postfix_str(f"{task} {writer.count(task)}/{args.per_task}")
                    if bar.disable:
                        log.info("%s: %d/%d (seed %d)", task, writer.count(task), args.per_task, seed)
                else:
                    writer.flush()
                    log.info("%s: seed %d failed its task on both tries; not kept", task, seed)
    except KeyboardInterrupt:
        for future in running:
            future.cancel()
        log.warning("interrupted: %d demonstrations kept in %s; continue with --resume", len(writer.entries),
                    args.out)
        raise
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
        bar.close()
    writer.flush()  # in (task, seed) order, whatever the workers did
    report = {t: {"kept": writer.count(t), "attempted": attempted[t]} for t in tasks}
    for t, r in report.items():
        log.info("%s: kept %d of %d attempts", t, r["kept"], r["attempted"])
    if not writer.entries:
        raise ConfigError("no demonstration completed its task; nothing written")
    log.info("%d demonstrations in %s (train on them with `lila train --data %s`)", len(writer.entries), args.out,
             args.out)
    if args.json:
        print_json({"tasks": report, "out": str(args.out), "style": args.style, "workers": workers})
    return EXIT_OK


def add(cli) -> None:  # type: ignore[no-untyped-def]
    p = cli.add_command("demos", help="record demonstrations: a scene's scripted expert, or a person at the arm",
                        description="A scene's scripted expert drives the robot through the one control loop (and "
                                    "its safety filter); each demonstration is replayed from its seed and kept only "
                                    "if it completes the task. Each kept one is written as it is verified, attempts "
                                    "run in parallel workers, and --resume continues an interrupted run. "
                                    "With --input DEVICE a person records instead, on any arm (a real one "
                                    "included): a live session with --controller (default endeff) in which each "
                                    "stretch between resets is one demonstration of --task, with --instruction "
                                    "as its words.")
    p.add_argument("--scene", help="the scene (scripted: required; a person's: optional, it sets the task up)")
    p.add_argument("--robot", help="robot (default: the scene's own)")
    p.add_argument("--tasks", default="all", help="all, or a comma-separated list")
    p.add_argument("--style", choices=["paper", "lila", "il"], default="lila",
                   help="paper: the paper's back off and repeat (reach, back to home, reach again; lift, lower, "
                        "lift; a pour tilted, turned back, tilted again); lila: this project's earlier back-and-forth "
                        "(the bundled models' before the paper's; the default); il: pure forward demonstrations")
    p.add_argument("--per-task", type=int, default=10, metavar="N",
                   help="demonstrations wanted per task (default 10; each tried up to --max-attempts times)")
    p.add_argument("--seed", type=int, default=None, help="scripted: the attempts' seeds (default 0); a person's: "
                                                          "the scene's layout (default: the setup's, or drawn)")
    p.add_argument("--annotations", metavar="FILE", help="utterances: JSON lines or the release's text format")
    p.add_argument("--max-attempts", type=int, default=3, help="attempts per wanted demonstration")
    p.add_argument("--max-seconds", type=float, default=60.0, help="longest demonstration")
    p.add_argument("--workers", type=int, help="parallel recording processes (default: one per core)")
    p.add_argument("--resume", action="store_true", help="add to the dataset already in --out")
    p.add_argument("--until", choices=("complete", "done"), default="complete",
                   help="end each demonstration when the task scores complete (default), or when the expert has "
                        "done every waypoint (pours turned upright again, the hand lifted away)")
    p.add_argument("--set", action="append", default=[], metavar="robot.KEY=VALUE",
                   help="the robot's or the scene's config for every demonstration, e.g. robot.reset_noise=0.1 "
                        "(start postures varied about home), scene.randomize=0.04 (layouts) or "
                        "scene.expert_wander=0.05 (the expert's hand drifting off its path, docs/breakfast.md); "
                        "with --input any "
                        "setup key (e.g. robot.host=172.16.0.2); repeatable")
    p.add_argument("--out", metavar="DIR", help="the dataset folder to write (required)")
    p.add_argument("--json", action="store_true",
                   help="print the summary (per task: kept and attempted) as JSON on stdout")
    person = p.add_argument_group("a person's demonstrations (--input)")
    person.add_argument("--input", metavar="I", help="the person's device, e.g. joystick or keyboard: a person "
                                                     "records, in real time")
    person.add_argument("--controller", metavar="C", help=f"what the device drives (default {DEFAULT_CONTROLLER}: "
                                                          "the end-effector baseline, no model needed)")
    person.add_argument("--task", help="the task's name, stored with each demonstration (with --scene, one of its "
                                       "tasks, which the scene sets up)")
    person.add_argument("--instruction", metavar="TEXT", help="the task in words: each demonstration's utterance")
    person.add_argument("--config", metavar="FILE", help="a setup YAML for the session (as lila-run --config)")
    person.add_argument("--duration", type=float, metavar="S", help="end the session after S seconds")
    person.add_argument("--log", metavar="DIR", help="the session's folder (default runs/session-<time>)")
    person.add_argument("--min-motion", type=float, default=0.1, metavar="RAD",
                        help="a stretch whose joints moved less than this in all is not kept (default 0.1)")
    p.set_defaults(handler=demos)
