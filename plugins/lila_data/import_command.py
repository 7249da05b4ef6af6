"""``lila import-lila``: the original release's pickles into the project's dataset format."""
from __future__ import annotations

import argparse
import logging
from pathlib import Path

from lila_core import ConfigError
from lila_core.cli.common import EXIT_OK, print_json

from .release import import_release

log = logging.getLogger("lila.import")


def import_lila(args: argparse.Namespace) -> int:
    src = Path(args.src)
    if args.out is None:
        raise ConfigError("--out: required (the dataset folder to write)")
    if not src.is_dir():
        raise ConfigError(f"SRC: {src} is not a folder (the release's lila-demonstrations-mturk/ or "
                          "il-demonstrations-mturk/)")
    dataset = import_release(src, style=args.style, data_hz=args.data_hz)
    out = dataset.save(Path(args.out))
    counts = {task: len(demos) for task, demos in dataset.by_task().items()}
    states = sum(len(d.q) for d in dataset.demos)
    log.info("imported %d demonstrations (%d states) of %d tasks at %.2f Hz into %s",
             len(dataset.demos), states, len(counts), dataset.data_hz, out)
    if args.json:
        print_json({"out": str(out), "tasks": counts, "demos": len(dataset.demos), "states": states,
                    "data_hz": dataset.data_hz})
    return EXIT_OK


def add(cli) -> None:  # type: ignore[no-untyped-def]
    p = cli.add_command("import-lila", help="import the original LILA release (TASK.pkl + TASK.jsonl per task)",
                        description="Reads a folder of the original release (e.g. lila-demonstrations-mturk/) "
                                    "through a restricted unpickler that allows only numpy arrays, and writes a "
                                    "dataset folder (index.json + one .npz per demonstration).")
    p.add_argument("src", help="release folder with TASK.pkl and TASK.jsonl files")
    p.add_argument("--out", help="dataset folder to write")
    p.add_argument("--style", choices=["paper", "lila", "il"], help="record the demonstration style")
    p.add_argument("--data-hz", type=float, help="sampling rate (default: estimated from the recorded velocities)")
    p.add_argument("--json", action="store_true", help="print a summary as JSON on stdout")
    p.set_defaults(handler=import_lila)
