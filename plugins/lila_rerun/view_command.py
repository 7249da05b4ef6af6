"""``lila view SESSION_DIR``: an existing session folder as a rerun recording (``session.rrd`` beside it, or
``--out``): its steps, the instructions as they changed, and its camera frames at the times they were taken."""
from __future__ import annotations

import argparse
import logging
from pathlib import Path

import numpy as np
import yaml

from lila_core import ConfigError
from lila_core.cli.common import EXIT_OK, print_json
from lila_core.pictures import frame_times
from lila_core.session import read_steps

from .recording import SessionRecording

log = logging.getLogger("lila.view")


def view(args: argparse.Namespace) -> int:
    folder = Path(args.session)
    if not (folder / "steps.jsonl").is_file():
        raise ConfigError(f"SESSION_DIR: {folder} is not a session folder (no steps.jsonl)")
    out = Path(args.out) if args.out else folder / "session.rrd"
    setup = yaml.safe_load((folder / "setup.yaml").read_text()) if (folder / "setup.yaml").is_file() else {}
    every = float(((setup or {}).get("log") or {}).get("picture_every_s", 1.0))
    steps = read_steps(folder)
    recording = SessionRecording(folder.name, save=None if args.spawn else out, spawn=args.spawn)
    said = None
    for record in steps:
        if record.get("instruction") != said:
            said = record.get("instruction")
            if said:
                understood = (f" -> {record['exemplar']!r} (similarity {record['similarity']:.2f}, "
                              f"{'accepted' if record['accepted'] else 'not accepted'})"
                              if record.get("exemplar") else "")
                recording.instruction(record["t"], f"{said!r}{understood}")
        recording.step(record)
    frames = frame_times(folder, every)
    if frames:
        from PIL import Image

        for path, t in frames:
            recording.frame(np.asarray(Image.open(path).convert("RGB")), t)
    recording.close()
    if not args.spawn:
        log.info("%d steps and %d frames of %s in %s (open it with `rerun %s`)", len(steps), len(frames), folder,
                 out, out)
    if args.json:
        print_json({"out": None if args.spawn else str(out), "steps": len(steps), "frames": len(frames)})
    return EXIT_OK


def add(cli) -> None:  # type: ignore[no-untyped-def]
    p = cli.add_command("view", help="a session folder as a rerun recording",
                        description="Writes a session folder's steps (joints, commands before and after the safety "
                                    "filter, the stick, the tool's path, safety events, the instructions) and its "
                                    "camera frames as a rerun recording on one timeline.")
    p.add_argument("session", metavar="SESSION_DIR")
    p.add_argument("--out", metavar="FILE.rrd", help="where to write it (default SESSION_DIR/session.rrd)")
    p.add_argument("--spawn", action="store_true", help="send it to a rerun viewer instead (needs a display)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler=view)
