"""Writing a dataset one demonstration at a time (``lila demos``), so an interrupted recording keeps what it made;
the folder is the core's format (``lila_core.datasets``)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from lila_core import ConfigError, LilaError
from lila_core.datasets import Demo, check_format, write_demo, write_index
from lila_core.jsonfile import read_object


def gripper_toggles(closed: np.ndarray | list[bool]) -> np.ndarray:
    """The step indices at which the gripper toggles (a demonstration's ``gripper``), from whether it is closed
    at each step; closed from the first step is a toggle at 0."""
    c = np.asarray(closed, dtype=bool)
    toggles = np.flatnonzero(c[1:] != c[:-1]) + 1
    return np.concatenate([[0], toggles]).astype(np.int64) if len(c) and c[0] else toggles.astype(np.int64)


class DatasetWriter:
    """Writes a dataset one demonstration at a time, so an interrupted recording keeps what it made.

    Each demonstration's ``.npz`` is written first, then ``index.json`` is replaced atomically; ``progress``
    (free-form, e.g. attempts per task) is kept in the index so a later run can resume where this one stopped.
    """

    def __init__(self, folder: Path, data_hz: float, resume: bool = False,
                 joint_range: tuple[list[float], list[float]] | None = None):
        self.folder = Path(folder)
        self.data_hz = data_hz
        self.joint_range = joint_range
        self.entries: list[dict[str, Any]] = []
        self.progress: dict[str, Any] = {}
        index_path = self.folder / "index.json"
        if index_path.is_file():
            if not resume:
                raise ConfigError(f"--out: {self.folder} already holds a dataset; give --resume to add to it, "
                                  f"or another folder")
            index = read_object(index_path)
            check_format(index, index_path)
            if abs(float(index.get("data_hz", 0)) - data_hz) > 1e-9:
                raise LilaError(f"{index_path}: recorded at {index.get('data_hz')} Hz, this run at {data_hz} Hz")
            self.entries = list(index.get("demos", []))
            self.progress = dict(index.get("progress", {}))
        self.folder.mkdir(parents=True, exist_ok=True)

    def count(self, task: str) -> int:
        return sum(e["task"] == task for e in self.entries)

    def add(self, demo: Demo, **extra: object) -> None:
        self.entries.append({**write_demo(self.folder, f"{demo.task}-{self.count(demo.task):03d}.npz", demo),
                             **extra})
        self.flush()

    def flush(self) -> None:
        # in a fixed order (task, then seed when recorded), whichever demonstration finished first
        self.entries.sort(key=lambda e: (e["task"], e.get("seed", -1), e["file"]))
        write_index(self.folder, self.data_hz, self.entries, self.joint_range, progress=self.progress)
