"""The session folder: ``steps.jsonl`` appended and flushed every step, ``summary.json`` at the end."""
from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np


def jsonable(value: Any) -> Any:
    """Numbers, arrays and sets as JSON values; non-finite numbers become null so every line stays valid JSON."""
    if isinstance(value, float | np.floating):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.ndarray):
        return [jsonable(v) for v in value.tolist()]
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, frozenset | set):
        return sorted(str(v) for v in value)
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, np.integer | np.bool_):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return value


def session_dir(requested: Path | None) -> Path:
    """The folder to write: ``requested`` unless it already holds a session, then a new subfolder of it."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = requested if requested is not None else Path("runs") / f"session-{stamp}"
    if (base / "steps.jsonl").exists():
        base = base / f"session-{stamp}"
    candidate, n = base, 1
    while (candidate / "steps.jsonl").exists():
        n += 1
        candidate = base.with_name(f"{base.name}-{n}")
    candidate.mkdir(parents=True, exist_ok=True)
    return candidate


class SessionLog:
    """Append-only step log; a killed session keeps every step written before the kill."""

    def __init__(self, folder: Path):
        self.folder = folder
        self._steps = open(folder / "steps.jsonl", "a", encoding="utf-8")
        self.count = 0

    def append(self, record: dict[str, Any]) -> None:
        self._steps.write(json.dumps(jsonable(record), allow_nan=False, separators=(",", ":")) + "\n")
        self._steps.flush()
        self.count += 1

    def write_summary(self, summary: dict[str, Any]) -> Path:
        path = self.folder / "summary.json"
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(jsonable(summary), indent=2, allow_nan=False) + "\n")
        tmp.replace(path)
        return path

    def close(self) -> None:
        if not self._steps.closed:
            self._steps.close()


class MemoryLog:
    """The session log's interface, kept in memory (studies read the steps back without touching disk)."""

    def __init__(self) -> None:
        self.steps: list[dict[str, Any]] = []
        self.summary: dict[str, Any] | None = None
        self.count = 0

    def append(self, record: dict[str, Any]) -> None:
        self.steps.append(record)
        self.count += 1

    def write_summary(self, summary: dict[str, Any]) -> None:
        self.summary = summary

    def close(self) -> None:
        """Nothing to release."""


def read_steps(folder: Path) -> list[dict[str, Any]]:
    """The step records of a session folder (a line cut short by a crash is skipped)."""
    out: list[dict[str, Any]] = []
    path = Path(folder) / "steps.jsonl"
    if not path.is_file():
        return out
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out
