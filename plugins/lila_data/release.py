"""Import of the original LILA release (``TASK.pkl`` + ``TASK.jsonl`` per task) through a restricted unpickler.

The pickles hold lists of demonstrations, each a list of float64 arrays (q, dq, tau: 21 values) and ``"<GRIP>"``
markers. Only numpy array reconstruction is allowed: any other global in a pickle is refused before it runs.
"""
from __future__ import annotations

import io
import json
import pickle
from pathlib import Path

import numpy as np

from lila_core import LilaError
from lila_core.datasets import Dataset, Demo

try:  # numpy's array rebuilder, the one function a release pickle may call
    from numpy._core.multiarray import _reconstruct
except ImportError:  # numpy 1
    from numpy.core.multiarray import _reconstruct  # type: ignore[no-redef]

GRIP = "<GRIP>"
#: what a release pickle may name, under either numpy's module path: nothing else is ever looked up
_ALLOWED = {
    ("numpy.core.multiarray", "_reconstruct"): _reconstruct,
    ("numpy._core.multiarray", "_reconstruct"): _reconstruct,
    ("numpy", "ndarray"): np.ndarray,
    ("numpy", "dtype"): np.dtype,
}


class UnsafePickle(LilaError):
    """A pickle asked for something other than numpy arrays."""


class ArraysOnlyUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str):  # type: ignore[no-untyped-def]
        target = _ALLOWED.get((module, name))
        if target is None:
            raise UnsafePickle(f"refused to load {module}.{name}: only numpy arrays are allowed in a release pickle")
        return target


def load_arrays_pickle(data: bytes) -> object:
    """Unpickle bytes that may only contain numpy arrays, lists, tuples, strings and numbers."""
    try:
        return ArraysOnlyUnpickler(io.BytesIO(data)).load()
    except UnsafePickle:
        raise
    except Exception as exc:
        raise LilaError(f"corrupt pickle: {type(exc).__name__}: {exc}") from None


def _parse_demo(raw: object, where: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if not isinstance(raw, list):
        raise LilaError(f"{where}: a demonstration must be a list, got {type(raw).__name__}")
    rows: list[np.ndarray] = []
    grips: list[int] = []
    for item in raw:
        if isinstance(item, str):
            if item != GRIP:
                raise LilaError(f"{where}: unexpected marker {item!r}")
            grips.append(len(rows))
            continue
        arr = np.asarray(item)
        if arr.dtype.kind != "f" or arr.shape != (21,):
            raise LilaError(f"{where}: expected float arrays of 21 values (q, dq, tau), got {arr.dtype} {arr.shape}")
        rows.append(arr)
    if len(rows) < 2:
        raise LilaError(f"{where}: fewer than two states")
    states = np.stack(rows)
    if not np.all(np.isfinite(states)):
        raise LilaError(f"{where}: non-finite values")
    return states[:, :7], states[:, 7:14], np.asarray(grips, dtype=np.int64)


def estimate_rate(demos: list[Demo]) -> float:
    """The sampling rate implied by recorded velocities: median of |dq| / |Δq| over moving steps."""
    ratios = []
    for d in demos:
        if d.dq is None:
            continue
        step = np.linalg.norm(np.diff(d.q, axis=0), axis=1)
        speed = np.linalg.norm(d.dq[:-1], axis=1)
        moving = step > 1e-3
        ratios.append(speed[moving] / step[moving])
    if not ratios:
        raise LilaError("cannot estimate the sampling rate: no recorded velocities")
    return float(np.median(np.concatenate(ratios)))


def import_release(src: Path, style: str | None = None, data_hz: float | None = None) -> Dataset:
    """Read every ``TASK.pkl`` / ``TASK.jsonl`` pair of a release folder into a Dataset."""
    src = Path(src)
    if not src.is_dir():
        raise LilaError(f"{src}: no such folder")
    pickles = sorted(src.glob("*.pkl"))
    if not pickles:
        raise LilaError(f"{src}: no TASK.pkl files (expected e.g. pick-banana.pkl with pick-banana.jsonl)")
    demos: list[Demo] = []
    for pkl in pickles:
        task = pkl.stem
        lang_path = pkl.with_suffix(".jsonl")
        if not lang_path.is_file():
            raise LilaError(f"{pkl}: missing {lang_path.name} with the utterances")
        try:
            raw = load_arrays_pickle(pkl.read_bytes())
        except UnsafePickle as exc:
            raise UnsafePickle(f"{pkl}: {exc}") from None
        except LilaError as exc:
            raise LilaError(f"{pkl}: {exc}") from None
        if not isinstance(raw, list):
            raise LilaError(f"{pkl}: expected a list of demonstrations")
        try:
            language = [json.loads(line) for line in lang_path.read_text().splitlines() if line.strip()]
        except json.JSONDecodeError as exc:
            raise LilaError(f"{lang_path}: not JSON lines ({exc})") from None
        if len(language) != len(raw):
            raise LilaError(f"{pkl.name} has {len(raw)} demonstrations but {lang_path.name} has {len(language)} lines")
        for i, (demo_raw, lang) in enumerate(zip(raw, language)):
            q, dq, grips = _parse_demo(demo_raw, f"{pkl.name} demo {i}")
            utterances = lang.get("language") if isinstance(lang, dict) else None
            if not isinstance(utterances, list) or not all(isinstance(u, str) for u in utterances):
                raise LilaError(f"{lang_path.name} line {i + 1}: expected {{\"id\": i, \"language\": [strings]}}")
            demos.append(Demo(task=task, q=q, dq=dq, gripper=grips, utterances=utterances, style=style))
    return Dataset(demos=demos, data_hz=data_hz or round(estimate_rate(demos), 2))


def read(folder: Path) -> Dataset | None:
    """The release as a dataset format (``register_datasets``): a folder where some ``TASK.pkl`` has its
    ``TASK.jsonl``, read as ``import_release`` reads it (every pickle then needs its utterances); None for any
    other folder."""
    folder = Path(folder)
    if not any(p.with_suffix(".jsonl").is_file() for p in folder.glob("*.pkl")):
        return None
    return import_release(folder)
