"""Demonstration datasets on disk: one folder, an ``index.json`` and one compressed ``.npz`` per demonstration.

``index.json``: ``{"format": "lila-dataset/1", "data_hz": 10.0, "demos": [{"file", "task", "utterances",
"style"}]}``; each ``.npz`` holds ``q`` (T×n joint positions), optionally ``dq`` (T×n) and ``gripper`` (the step
indices at which the gripper toggles).
"""
from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import LilaError
from .jsonfile import read_object

FORMAT = "lila-dataset/1"


def gripper_closed(toggles: np.ndarray | list[int], length: int) -> np.ndarray:
    """Whether the gripper is closed at each of ``length`` steps (1.0 or 0.0), from its toggles."""
    marks = np.zeros(length, dtype=int)
    for i in np.asarray(toggles, dtype=int):
        if 0 <= i < length:
            marks[i] += 1
    return (np.cumsum(marks) % 2).astype(float)


@dataclass
class Demo:
    task: str
    q: np.ndarray
    utterances: list[str]
    dq: np.ndarray | None = None
    gripper: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    style: str | None = None


@dataclass
class Dataset:
    demos: list[Demo]
    data_hz: float
    #: the joint limits (q_min, q_max) of the arm the demonstrations were recorded on, when known: a model
    #: trained on them is for an arm with those limits (``index.json``'s ``joint_range``)
    joint_range: tuple[list[float], list[float]] | None = None

    @property
    def tasks(self) -> list[str]:
        return sorted({d.task for d in self.demos})

    def utterance_pairs(self) -> list[tuple[str, str]]:
        """Every distinct (utterance, task), sorted: the exemplars a model trained on this dataset carries."""
        return sorted({(u, d.task) for d in self.demos for u in d.utterances})

    @property
    def dof(self) -> int:
        return int(self.demos[0].q.shape[1])

    def by_task(self) -> dict[str, list[Demo]]:
        out: dict[str, list[Demo]] = {}
        for d in self.demos:
            out.setdefault(d.task, []).append(d)
        return out

    def save(self, folder: Path) -> Path:
        folder.mkdir(parents=True, exist_ok=True)
        entries: list[dict[str, Any]] = []
        counts: dict[str, int] = {}
        for demo in self.demos:
            k = counts[demo.task] = counts.get(demo.task, -1) + 1
            entries.append(write_demo(folder, f"{demo.task}-{k:03d}.npz", demo))
        write_index(folder, self.data_hz, entries, self.joint_range)
        return folder

    @classmethod
    def load(cls, folder: Path) -> Dataset:
        """Read and check a dataset; every problem is a LilaError naming the file."""
        folder = Path(folder)
        if not folder.is_dir():
            raise LilaError(f"{folder}: not a dataset: no such folder")
        index_path = folder / "index.json"
        if not index_path.is_file():  # another format a plugin reads (a LeRobot dataset, the original release)
            from .plugins import registry

            formats = registry()
            for name in formats.names("datasets"):
                found = formats.get("datasets", name).factory(folder)
                if found is not None:
                    return found
            raise LilaError(f"{folder}: not a dataset (no index.json, and no installed format reads it: "
                            f"{', '.join(formats.names('datasets')) or 'none'}); make one with `lila demos` or "
                            f"`lila import-lila`")
        index = read_object(index_path)
        check_format(index, index_path)
        demos = []
        for i, entry in enumerate(index.get("demos", [])):
            try:
                demos.append(_load_demo(folder, entry))
            except (KeyError, TypeError, ValueError, OSError, zipfile.BadZipFile) as exc:
                raise LilaError(f"{index_path}: demo {i}: {exc}") from None
        if not demos:
            raise LilaError(f"{index_path}: no demonstrations")
        dofs = {d.q.shape[1] for d in demos}
        if len(dofs) != 1:
            raise LilaError(f"{index_path}: demonstrations mix joint counts {sorted(dofs)}")
        hz = index.get("data_hz")
        if not isinstance(hz, int | float) or not hz > 0:
            raise LilaError(f"{index_path}: data_hz must be a positive number")
        return cls(demos=demos, data_hz=float(hz), joint_range=read_joint_range(index, index_path, dofs.pop()))


def check_format(index: dict[str, Any], path: Path) -> None:
    """An index.json of this format, or a LilaError saying what it holds instead."""
    if "format" not in index:
        raise LilaError(f"{path}: no \"format\" field (a dataset's index.json says \"format\": \"{FORMAT}\")")
    if index["format"] != FORMAT:
        raise LilaError(f"{path}: unknown format {index['format']!r}; expected {FORMAT}")


def read_joint_range(meta: dict[str, Any], path: Path, dof: int) -> tuple[list[float], list[float]] | None:
    """A file's optional ``joint_range`` ({"q_min": [...], "q_max": [...]}, one value per joint), checked."""
    raw = meta.get("joint_range")
    if raw is None:
        return None
    try:
        lo, hi = [float(x) for x in raw["q_min"]], [float(x) for x in raw["q_max"]]
    except (KeyError, TypeError, ValueError):
        raise LilaError(f"{path}: joint_range must be {{\"q_min\": [...], \"q_max\": [...]}}") from None
    if len(lo) != dof or len(hi) != dof or not all(a < b for a, b in zip(lo, hi)):
        raise LilaError(f"{path}: joint_range needs {dof} increasing (q_min, q_max) pairs")
    return lo, hi


def _load_demo(folder: Path, entry: dict[str, Any]) -> Demo:
    path = folder / entry["file"]
    with np.load(path, allow_pickle=False) as npz:
        q = np.asarray(npz["q"], dtype=np.float64)
        dq = np.asarray(npz["dq"], dtype=np.float64) if "dq" in npz else None
        gripper = np.asarray(npz["gripper"], dtype=np.int64) if "gripper" in npz else np.zeros(0, np.int64)
    if q.ndim != 2 or q.shape[0] < 2:
        raise ValueError(f"{path.name}: q must be T×n with T ≥ 2, got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"{path.name}: q has non-finite values")
    utterances = entry.get("utterances") or []
    if not all(isinstance(u, str) for u in utterances):
        raise ValueError("utterances must be strings")
    return Demo(task=str(entry["task"]), q=q, dq=dq, gripper=gripper, utterances=list(utterances),
                style=entry.get("style"))


def write_demo(folder: Path, name: str, demo: Demo) -> dict[str, Any]:
    """One demonstration's ``.npz`` in ``folder``, as ``name``; returns its ``index.json`` entry."""
    arrays: dict[str, Any] = {"q": demo.q, "gripper": np.asarray(demo.gripper, dtype=np.int64)}
    if demo.dq is not None:
        arrays["dq"] = demo.dq
    np.savez_compressed(folder / name, **arrays)
    return {"file": name, "task": demo.task, "utterances": demo.utterances, "style": demo.style}


def write_index(folder: Path, data_hz: float, entries: list[dict[str, Any]],
                joint_range: tuple[list[float], list[float]] | None = None, **extra: Any) -> None:
    """``index.json`` of these entries, replaced atomically (a reader never sees half of it); ``extra`` fields
    (a recording's ``progress``) are kept beside the format's own."""
    index: dict[str, Any] = {"format": FORMAT, "data_hz": data_hz, "demos": entries, **extra}
    if joint_range is not None:
        index["joint_range"] = {"q_min": list(joint_range[0]), "q_max": list(joint_range[1])}
    tmp = folder / "index.json.tmp"
    tmp.write_text(json.dumps(index, indent=1) + "\n")
    tmp.replace(folder / "index.json")
