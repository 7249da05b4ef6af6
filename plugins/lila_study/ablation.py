"""``lila ablation``: the appendix's sample-efficiency ablation — LILA and imitation trained on 10 / 20 / 30
demonstrations per task with 1× / 3× / 5× noise augmentation, each scored by a simulated-user study.

Models are trained by the ``lila train`` command (whatever plugin provides it), never by importing it.
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import subprocess
import sys
from pathlib import Path

from lila_core import ConfigError, LilaError
from lila_core.assemble import robot_and_scene
from lila_core.cli.common import EXIT_OK, load_plugins, print_json, scene_tasks
from lila_core.datasets import Dataset

from .plots import _plt
from .study import Method, Plan, aggregate, run_study

log = logging.getLogger("lila.ablation")


def _numbers(text: str, what: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ConfigError(f"--{what}: a comma-separated list of whole numbers, e.g. 10,20,30") from None
    if not values or min(values) < 1:
        raise ConfigError(f"--{what}: give at least one number ≥ 1")
    return values


def _subset(source: Path, n: int, out: Path) -> Path:
    data = Dataset.load(source)
    demos = [d for task_demos in data.by_task().values() for d in task_demos[:n]]
    if any(len(v) < n for v in data.by_task().values()):
        log.warning("%s has fewer than %d demonstrations of some task; using all there are", source, n)
    return Dataset(demos, data.data_hz).save(out)


def _train(data: Path, arch: str, rounds: int, epochs: int, seed: int, out: Path) -> Path:
    lila = Path(sys.executable).with_name("lila")
    cmd = [str(lila) if lila.exists() else "lila", "train", "--data", str(data), "--arch", arch, "--rounds",
           str(rounds), "--epochs", str(epochs), "--seed", str(seed), "--out", str(out), "-q"]
    res = subprocess.run(cmd, capture_output=True, text=True, env=os.environ.copy())
    if res.returncode != 0:
        raise LilaError(f"training {arch} on {data} failed: {res.stderr.strip().splitlines()[-1:]}")
    return out


def ablation(args: argparse.Namespace) -> int:
    demos, rounds = _numbers(args.demos, "demos"), _numbers(args.rounds, "rounds")
    if args.out is None:
        raise ConfigError("--out: required (the folder for datasets, models, results and the plot)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    robot, scene, _ = robot_and_scene(load_plugins(report=False).registry, args.scene, None)
    try:
        if scene is None:  # no scene named (an empty --scene)
            raise ConfigError("--scene: required")
        tasks = scene_tasks(scene, args.tasks)
    finally:
        robot.close()
    sources = {"lila": Path(args.lila_demos), "imitation": Path(args.il_demos)}
    rows = []
    for n in demos:
        for arch, source in sources.items():
            data = _subset(source, n, out / f"data-{arch}-{n}")
            for r in rounds:
                label = f"{arch}-{n}x{r}"
                model = _train(data, arch, r, args.epochs, args.seed, out / "models" / label)
                plan = Plan(args.scene, None, (Method(label, arch, model),), args.users, args.seed,
                            args.max_seconds, (), tasks)
                episodes = run_study(plan, args.workers or os.cpu_count() or 1)
                rate = aggregate(episodes, ("complete",))["methods"][label]["subtasks"]["complete"]
                rows.append({"method": arch, "demos": n, "rounds": r, "complete": rate})
                log.info("%s: %d demonstrations per task, %dx augmentation: %.0f%% complete", arch, n, r, 100 * rate)
    (out / "ablation.json").write_text(json.dumps(rows, indent=2) + "\n")
    plot(out / "ablation.png", rows)
    if args.json:
        print_json(rows)
    else:
        for row in rows:
            print(f"{row['method']}: {row['demos']} demos, {row['rounds']}x: {row['complete']:.0%}")
    return EXIT_OK


def plot(path: Path, rows: list[dict]) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), sharey=True)
    for ax, arch in zip(axes, ("lila", "imitation")):
        for r in sorted({row["rounds"] for row in rows}):
            pts = sorted((row["demos"], row["complete"]) for row in rows
                         if row["method"] == arch and row["rounds"] == r)
            if pts:
                ax.plot(*zip(*pts), "o-", label=f"{r}x augmentation")
        ax.set_title(arch, fontsize=10)
        ax.set_xlabel("demonstrations per task")
        ax.set_ylim(-0.05, 1.05)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("tasks completed")
    fig.suptitle("Sample efficiency (simulated users)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def add(cli) -> None:  # type: ignore[no-untyped-def]
    p = cli.add_command("ablation", help="sample-efficiency ablation: LILA and imitation vs demonstrations and "
                                         "augmentation",
                        description="Trains LILA (on LILA-style demonstrations) and imitation (on pure ones) with "
                                    "the first N demonstrations per task and R rounds of noise augmentation, runs a "
                                    "simulated-user study on each model, and plots completion (the appendix's "
                                    "ablation).")
    p.add_argument("--scene", default="breakfast")
    p.add_argument("--lila-demos", required=True, metavar="DIR", help="LILA-style dataset (lila demos --style lila)")
    p.add_argument("--il-demos", required=True, metavar="DIR", help="pure dataset (lila demos --style il)")
    p.add_argument("--demos", default="10,20,30", help="demonstrations per task (default 10,20,30)")
    p.add_argument("--rounds", default="1,3,5", help="augmentation rounds (default 1,3,5)")
    p.add_argument("--epochs", type=int, default=20, help="training epochs (default: the full recipe's 20)")
    p.add_argument("--users", type=int, default=4)
    p.add_argument("--tasks", default="all")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-seconds", type=float, default=60.0)
    p.add_argument("--workers", type=int)
    p.add_argument("--out", metavar="DIR")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler=ablation)
