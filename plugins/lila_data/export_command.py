"""``lila export --format lerobot SOURCE OUT``: demonstrations or session folders as a LeRobot dataset
(lerobot.py here has the format). SOURCE is a dataset folder (``lila demos``, ``lila import-lila``), a session
folder, or a folder of session folders (``runs/``); each session gives one episode per stretch between its
resets (as ``lila demos --input`` cuts them), with what passed the safety filter as the action and the camera's
frames as video where the session recorded them (each held until the next, at the session's rate)."""
from __future__ import annotations

import argparse
import logging
from pathlib import Path

import numpy as np
import yaml

from lila_core import ConfigError, LilaError
from lila_core.cli.common import EXIT_OK, print_json
from lila_core.datasets import Dataset, gripper_closed
from lila_core.jsonfile import read_object
from lila_core.pictures import frame_times
from lila_core.session import read_steps

from . import lerobot
from .person_demos import stretches

log = logging.getLogger("lila.export")


def from_dataset(folder: Path) -> tuple[list[lerobot.Episode], float, tuple | None]:
    data = Dataset.load(folder)
    episodes = []
    for d in data.demos:
        action = d.dq if d.dq is not None else np.gradient(d.q, axis=0) * data.data_hz
        episodes.append(lerobot.Episode(q=d.q, action=action, gripper=gripper_closed(d.gripper, len(d.q)), task=d.task,
                                        utterances=list(d.utterances) or [d.task]))
    return episodes, data.data_hz, data.joint_range


def _setup_of(folder: Path) -> dict:
    """A session's setup.yaml (empty without one): its rate, its pictures' interval, its robot."""
    path = folder / "setup.yaml"
    return (yaml.safe_load(path.read_text()) if path.is_file() else {}) or {}


def from_sessions(folders: list[Path]) -> tuple[list[lerobot.Episode], float, tuple | None]:
    episodes, rates, joint_range = [], set(), None
    for folder in folders:
        setup = _setup_of(folder)
        hz = float((setup.get("robot") or {}).get("control_hz", 20.0))
        every = float((setup.get("log") or {}).get("picture_every_s", 1.0))
        rates.add(hz)
        summary = read_object(folder / "summary.json") if (folder / "summary.json").is_file() else {}
        if summary.get("joint_range"):
            joint_range = (summary["joint_range"]["q_min"], summary["joint_range"]["q_max"])
        frames = frame_times(folder, every)
        times = np.array([t for _, t in frames])
        for stretch in stretches(read_steps(folder)):
            records = stretch.records
            said = next((r["instruction"] for r in records if r.get("instruction") and r.get("accepted")), None)
            said = said or next((r["instruction"] for r in records if r.get("instruction")), None)
            task = next((r["task"] for r in records if r.get("task")), None) or "session"
            action = np.array([r["cmd_safe"] for r in records], dtype=float)
            # each step shows the newest frame taken at or before it (the first one before any was taken)
            held = [frames[max(0, int(np.searchsorted(times, r["t"] + 1e-9, side="right")) - 1)][0]
                    for r in records] if frames else []
            episodes.append(lerobot.Episode(q=stretch.q, action=action,
                                            gripper=np.array([float(r["gripper"]) for r in records]), task=task,
                                            utterances=[said or task], frames=held))
    if len(rates) > 1:
        raise LilaError(f"the sessions ran at different rates ({', '.join(f'{r:g}' for r in sorted(rates))} Hz); "
                        "a LeRobot dataset has one")
    return episodes, rates.pop() if rates else 20.0, joint_range


def export(args: argparse.Namespace) -> int:
    source, out = Path(args.source), Path(args.out)
    if not source.is_dir():
        raise ConfigError(f"SOURCE: {source} is not a folder")
    if (source / "index.json").is_file() or lerobot.is_lerobot(source):
        episodes, hz, joint_range = from_dataset(source)
        kind = "dataset"
        robot_type = args.robot_type
    else:
        sessions = [source] if (source / "steps.jsonl").is_file() else \
            sorted(p.parent for p in source.glob("*/steps.jsonl"))
        if not sessions:
            raise ConfigError(f"SOURCE: {source} holds no dataset (index.json) and no session (steps.jsonl)")
        episodes, hz, joint_range = from_sessions(sessions)
        kind = f"{len(sessions)} session(s)"
        robot_type = args.robot_type or (_setup_of(sessions[0]).get("robot") or {}).get("type")
    info = lerobot.write(out, episodes, hz, robot_type=robot_type, joint_range=joint_range)
    log.info("LeRobot %s dataset in %s: %d episodes, %d frames, %s (from the %s in %s)", info["codebase_version"],
             out, info["total_episodes"], info["total_frames"], "with video" if info["video_path"] else "no video",
             kind, source)
    if args.json:
        print_json({"out": str(out), "episodes": info["total_episodes"], "frames": info["total_frames"],
                    "tasks": info["total_tasks"], "fps": info["fps"], "video": bool(info["video_path"])})
    return EXIT_OK


def add(cli) -> None:  # type: ignore[no-untyped-def]
    p = cli.add_command("export", help="write demonstrations or sessions in another format (LeRobot)",
                        description="Writes a dataset folder, a session folder or a folder of sessions as a "
                                    "LeRobot dataset (format v3.0: parquet episodes, meta/ info, tasks and stats, "
                                    "the camera as mp4 where recorded). `lila train --data` reads one back.")
    p.add_argument("--format", choices=["lerobot"], default="lerobot")
    p.add_argument("source", metavar="SOURCE", help="a dataset folder, a session folder, or a folder of sessions")
    p.add_argument("out", metavar="OUT", help="the LeRobot dataset folder to write")
    p.add_argument("--robot-type", default=None, help="info.json's robot_type (default: a session's robot, e.g. "
                                                      "panda-bullet; none for a dataset)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler=export)
