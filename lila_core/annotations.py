"""Crowd annotations: JSON lines ``{"worker", "task", "utterance"}``, and the release's plain-text format.

The release's ``full-annotations.txt`` lists, under each task heading, one utterance per worker in the same
worker order for every task; :func:`from_release_text` turns it into rows with workers ``w01``, ``w02``, ….
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

from .errors import LilaError

#: the release's headings -> its task names (file stems)
RELEASE_HEADINGS = {"pick banana": "pick-banana", "pick fruit basket": "pick-fruit-basket",
                    "pick cereal": "pick-cereal", "pour bowl": "pour-cereal", "pour cup": "pour-coffee"}


@dataclass(frozen=True)
class Annotation:
    worker: str
    task: str
    utterance: str


def task_name(heading: str) -> str:
    key = " ".join(heading.lower().split())
    return RELEASE_HEADINGS.get(key, re.sub(r"[^a-z0-9]+", "-", key).strip("-"))


def from_release_text(path: Path) -> list[Annotation]:
    """Blocks separated by blank lines alternate: a heading, then that task's utterances in worker order."""
    blocks = [b.strip().splitlines() for b in re.split(r"\n\s*\n", Path(path).read_text().strip()) if b.strip()]
    if len(blocks) % 2:
        raise LilaError(f"{path}: expected alternating heading and utterance blocks")
    rows = []
    for heading, lines in zip(blocks[::2], blocks[1::2]):
        if len(heading) != 1:
            raise LilaError(f"{path}: a heading must be one line, got {heading[:2]}")
        task = task_name(heading[0])
        rows += [Annotation(f"w{i + 1:02d}", task, u.strip()) for i, u in enumerate(lines)]
    return rows


def read_jsonl(path: Path) -> list[Annotation]:
    rows = []
    for n, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
            rows.append(Annotation(str(obj["worker"]), str(obj["task"]), str(obj["utterance"])))
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise LilaError(f"{path}:{n}: expected {{\"worker\", \"task\", \"utterance\"}} ({exc})") from None
    return rows


def read(path: Path) -> list[Annotation]:
    """JSON lines, or the release's text format when the file does not start with '{'."""
    path = Path(path)
    if not path.is_file():
        raise LilaError(f"{path}: no such file")
    text = path.read_text().lstrip()
    return read_jsonl(path) if text.startswith("{") else from_release_text(path)
