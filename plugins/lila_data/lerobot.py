"""LeRobot datasets (format v3.0, as lerobot 0.4 reads them), written and read with pyarrow (and PyAV for video),
without lerobot itself: ``lila export --format lerobot`` writes one, ``Dataset.load`` reads one.

Layout: ``meta/info.json``, ``meta/stats.json``, ``meta/tasks.parquet``, ``meta/episodes/chunk-000/file-000.parquet``
and one ``data/chunk-CCC/file-FFF.parquet`` per episode (episode k in file k; 1000 files a chunk), with
``videos/observation.images.camera/chunk-CCC/file-FFF.mp4`` beside it where camera frames were recorded.

Features: ``observation.state`` (the joint positions, rad), ``action`` (the joint velocities, rad/s: what passed
the safety filter in a session, the recorded or differenced velocities of a demonstration),
``observation.gripper`` (1 closed, 0 open), the camera as video where recorded, and LeRobot's own
``timestamp``, ``frame_index``, ``episode_index``, ``index`` and ``task_index``. Each episode's task is its
instruction in words; the episodes table also keeps lila's task name and all its utterances (``lila/task``,
``lila/utterances``), and ``info.json`` the arm's joint range (``lila.joint_range``), so a round trip loses
nothing LILA trains on.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lila_core import ConfigError, LilaError

VERSION = "v3.0"
CHUNK = 1000
CAMERA = "observation.images.camera"
DEFAULTS = ("timestamp", "frame_index", "episode_index", "index", "task_index")
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)


@dataclass
class Episode:
    """One episode to write: joint positions and velocities at the dataset's rate, the gripper, its words."""

    q: np.ndarray  # T×n
    action: np.ndarray  # T×n
    gripper: np.ndarray  # T, 1 closed
    task: str  # lila's task name
    utterances: list[str]
    frames: list[Path] = field(default_factory=list)  # one image file per step, or none


def _pyarrow():  # type: ignore[no-untyped-def]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise LilaError("LeRobot datasets need pyarrow (pip install -e '.[lerobot]')") from None
    return pa, pq


def _file(k: int) -> tuple[int, int]:
    return k // CHUNK, k % CHUNK


def _stats(values: np.ndarray) -> dict[str, list]:
    """LeRobot's per-feature statistics of a T×d array: min, max, mean, std, count and the quantiles."""
    v = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
    out = {"min": v.min(0).tolist(), "max": v.max(0).tolist(), "mean": v.mean(0).tolist(),
           "std": v.std(0).tolist(), "count": [int(len(v))]}
    for q in QUANTILES:
        out[f"q{round(q * 100):02d}"] = np.quantile(v, q, axis=0).tolist()
    return out


def _tasks_table(pa, tasks: list[str]):  # type: ignore[no-untyped-def]
    """``meta/tasks.parquet``: the task strings as the table's (pandas) index, ``task_index`` its one column, as
    LeRobot reads it back with pandas (the pandas metadata is what restores the index)."""
    pandas = {"index_columns": ["task"], "column_indexes": [],
              "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
                           "numpy_type": "int64", "metadata": None},
                          {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object",
                           "metadata": None}],
              "creator": {"library": "pyarrow", "version": pa.__version__}, "pandas_version": "2.2.0"}
    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "task": pa.array(tasks, pa.string())})
    return table.replace_schema_metadata({b"pandas": json.dumps(pandas).encode()})


def _video(path: Path, frames: list[Path], fps: int) -> tuple[int, int]:
    """The frames (image files, one per step) as an H.264 mp4 at ``fps``: frame i at i/fps, keyframes every
    second frame, no B-frames (LeRobot decodes by timestamp)."""
    try:
        import av
    except ImportError:
        raise LilaError("camera frames as video need PyAV (pip install -e '.[lerobot]')") from None
    from fractions import Fraction

    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    first = Image.open(frames[0]).convert("RGB")
    w, h = first.width // 2 * 2, first.height // 2 * 2
    with av.open(str(path), "w") as container:
        stream = container.add_stream("libx264", rate=fps, options={"g": "2", "bf": "0", "crf": "23"})
        stream.width, stream.height, stream.pix_fmt = w, h, "yuv420p"
        stream.codec_context.time_base = Fraction(1, fps)
        cache: dict[Path, np.ndarray] = {}
        for i, frame_path in enumerate(frames):
            if frame_path not in cache:
                cache.clear()
                cache[frame_path] = np.asarray(Image.open(frame_path).convert("RGB"))[:h, :w]
            frame = av.VideoFrame.from_ndarray(cache[frame_path], format="rgb24")
            frame.pts, frame.time_base = i, Fraction(1, fps)
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return h, w


def write(out: Path, episodes: list[Episode], fps: float, robot_type: str | None = None,
          joint_range: tuple[list[float], list[float]] | None = None) -> dict:
    """Write ``episodes`` as a LeRobot dataset in ``out`` (which must not hold one); returns its info."""
    pa, pq = _pyarrow()
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise ConfigError(f"OUT: {out} is not empty (a LeRobot dataset is a folder of its own; give a new one)")
    if not episodes:
        raise LilaError("nothing to export: no episodes")
    if len({e.q.shape[1] for e in episodes}) != 1:
        raise LilaError(f"the episodes mix joint counts {sorted({e.q.shape[1] for e in episodes})}; a LeRobot "
                        "dataset has one state shape")
    if any(e.frames for e in episodes) and not all(e.frames for e in episodes):
        raise LilaError("some sessions recorded camera frames and some did not; export them separately (a LeRobot "
                        "dataset's episodes all have the camera or none does)")
    rate = int(round(fps))
    if abs(rate - fps) > 1e-6:
        raise LilaError(f"LeRobot datasets have a whole number of frames per second; this data is at {fps:g} Hz")
    n = episodes[0].q.shape[1]
    texts = sorted({e.utterances[0] for e in episodes})
    task_of = {t: i for i, t in enumerate(texts)}
    video = any(e.frames for e in episodes)
    joints = [f"joint_{j + 1}" for j in range(n)]
    start, shape = 0, None
    rows: list[dict[str, Any]] = []
    columns: dict[str, list[np.ndarray]] = {}  # each statistic's values, episode by episode
    for k, e in enumerate(episodes):
        t_len = len(e.q)
        c, f = _file(k)
        vector = pa.list_(pa.field("item", pa.float32()), n)  # as the datasets library writes a Sequence
        fsl = lambda a, v=vector: pa.FixedSizeListArray.from_arrays(  # noqa: E731
            pa.array(np.asarray(a, np.float32).ravel()), type=v)
        table = pa.table({
            "observation.state": fsl(e.q), "action": fsl(e.action),
            "observation.gripper": pa.array(np.asarray(e.gripper, np.float32)),
            "timestamp": pa.array((np.arange(t_len) / rate).astype(np.float32)),
            "frame_index": pa.array(np.arange(t_len), pa.int64()),
            "episode_index": pa.array(np.full(t_len, k), pa.int64()),
            "index": pa.array(np.arange(start, start + t_len), pa.int64()),
            "task_index": pa.array(np.full(t_len, task_of[e.utterances[0]]), pa.int64())})
        path = out / f"data/chunk-{c:03d}/file-{f:03d}.parquet"
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, path)
        for name in ("observation.state", "action"):
            columns.setdefault(name, []).append(np.asarray(getattr(e, "q" if name == "observation.state" else name)))
        columns.setdefault("observation.gripper", []).append(np.asarray(e.gripper, dtype=float)[:, None])
        for name, values in (("timestamp", np.arange(t_len) / rate), ("frame_index", np.arange(t_len)),
                             ("episode_index", np.full(t_len, k)), ("index", np.arange(start, start + t_len)),
                             ("task_index", np.full(t_len, task_of[e.utterances[0]]))):
            columns.setdefault(name, []).append(np.asarray(values, dtype=float)[:, None])
        row: dict[str, Any] = {"episode_index": k, "tasks": [e.utterances[0]], "length": t_len,
                               "data/chunk_index": c, "data/file_index": f, "dataset_from_index": start,
                               "dataset_to_index": start + t_len}
        if video:
            if len(e.frames) != t_len:
                raise LilaError(f"episode {k}: {len(e.frames)} camera frames for {t_len} steps")
            shape = _video(out / f"videos/{CAMERA}/chunk-{c:03d}/file-{f:03d}.mp4", e.frames, rate)
            row.update({f"videos/{CAMERA}/chunk_index": c, f"videos/{CAMERA}/file_index": f,
                        f"videos/{CAMERA}/from_timestamp": 0.0, f"videos/{CAMERA}/to_timestamp": t_len / rate})
        row.update({"meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0, "lila/task": e.task,
                    "lila/utterances": list(e.utterances)})
        rows.append(row)
        start += t_len
    (out / "meta/episodes/chunk-000").mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_pylist(rows), out / "meta/episodes/chunk-000/file-000.parquet")
    pq.write_table(_tasks_table(pa, texts), out / "meta/tasks.parquet")
    scalar = {"dtype": "float32", "shape": [1], "names": None}
    features: dict[str, Any] = {
        "observation.state": {"dtype": "float32", "shape": [n], "names": joints},
        "action": {"dtype": "float32", "shape": [n], "names": joints},
        "observation.gripper": {**scalar, "names": ["closed"]},
        "timestamp": scalar, **{name: {"dtype": "int64", "shape": [1], "names": None} for name in DEFAULTS[1:]}}
    if video and shape is not None:
        features[CAMERA] = {"dtype": "video", "shape": [shape[0], shape[1], 3],
                            "names": ["height", "width", "channels"],
                            "info": {"video.height": shape[0], "video.width": shape[1], "video.codec": "h264",
                                     "video.pix_fmt": "yuv420p", "video.is_depth_map": False, "video.fps": rate,
                                     "video.channels": 3, "has_audio": False}}
    info = {"codebase_version": VERSION, "robot_type": robot_type, "total_episodes": len(episodes),
            "total_frames": start, "total_tasks": len(texts), "chunks_size": CHUNK, "data_files_size_in_mb": 100,
            "video_files_size_in_mb": 200, "fps": rate, "splits": {"train": f"0:{len(episodes)}"},
            "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
            "video_path": "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4" if video else None,
            "features": features}
    if joint_range is not None:
        info["lila"] = {"joint_range": {"q_min": list(joint_range[0]), "q_max": list(joint_range[1])}}
    (out / "meta" / "info.json").write_text(json.dumps(info, indent=2) + "\n")
    stats = {name: _stats(np.concatenate(parts)) for name, parts in columns.items()}
    (out / "meta" / "stats.json").write_text(json.dumps(stats, indent=1) + "\n")
    return info


def is_lerobot(folder: Path) -> bool:
    return (Path(folder) / "meta" / "info.json").is_file()


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")[:60] or "task"


def _task_names(pq, path: Path) -> dict[int, str]:  # type: ignore[no-untyped-def]
    """``task_index`` -> task string of ``meta/tasks.parquet``, from the pandas index LeRobot writes (a column
    ``task``, or pandas' own ``__index_level_0__``)."""
    try:
        table = pq.read_table(path)
    except (OSError, ValueError) as exc:
        raise LilaError(f"{path}: cannot read the tasks ({exc})") from None
    names = table.column_names
    text = next((c for c in ("task", "__index_level_0__") if c in names), None)
    if text is None or "task_index" not in names:
        raise LilaError(f"{path}: no task strings (expected a 'task' index and a 'task_index' column)")
    return {int(i): str(t) for i, t in zip(table.column("task_index").to_pylist(), table.column(text).to_pylist())}


def read(folder: Path):  # type: ignore[no-untyped-def]
    """A LeRobot dataset of joint states and task texts as a lila :class:`~lila_core.datasets.Dataset` (None for
    a folder without ``meta/info.json``: not this format): each episode a demonstration, ``observation.state`` its
    joint path, its task text the utterance (lila's own task name and utterances when it was exported from here),
    ``observation.gripper`` (when present) the toggles."""
    from lila_core.datasets import Dataset, Demo, read_joint_range

    from .writer import gripper_toggles

    folder = Path(folder)
    if not is_lerobot(folder):
        return None
    pa, pq = _pyarrow()
    info_path = folder / "meta" / "info.json"
    try:
        info = json.loads(info_path.read_text())
        version = str(info["codebase_version"])
        fps = float(info["fps"])
        features = info["features"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise LilaError(f"{info_path}: not a LeRobot dataset's info ({exc})") from None
    if not version.startswith("v3."):
        raise LilaError(f"{info_path}: LeRobot format {version}; this reads v3.x (convert older ones with "
                        "lerobot's own converter)")
    if "observation.state" not in features:
        raise LilaError(f"{info_path}: no observation.state feature (the joint states LILA trains on)")
    texts = _task_names(pq, folder / "meta" / "tasks.parquet")
    extra: dict[int, dict] = {}
    for path in sorted((folder / "meta" / "episodes").glob("*/*.parquet")):
        for row in pq.read_table(path).to_pylist():
            extra[int(row["episode_index"])] = row
    files = sorted((folder / "data").glob("*/*.parquet"))
    if not files:
        raise LilaError(f"{folder}/data: no parquet files")
    wanted = ["observation.state", "episode_index", "frame_index", "task_index"]
    has_gripper = "observation.gripper" in features
    try:
        tables = [pq.read_table(p, columns=wanted + (["observation.gripper"] if has_gripper else [])) for p in files]
    except (OSError, ValueError, KeyError) as exc:  # a missing column, a corrupt file
        raise LilaError(f"{folder}/data: {exc}") from None
    table = pa.concat_tables(tables)
    try:
        state = np.asarray(table.column("observation.state").to_pylist(), dtype=float)
    except ValueError:
        raise LilaError(f"{folder}/data: observation.state rows of different lengths") from None
    if state.ndim != 2:
        raise LilaError(f"{folder}/data: observation.state is not one vector of joint positions per row")
    episode = table.column("episode_index").to_numpy()
    frame = table.column("frame_index").to_numpy()
    task_index = table.column("task_index").to_numpy()
    closed = table.column("observation.gripper").to_numpy() > 0.5 if has_gripper else None
    demos = []
    for k in np.unique(episode):
        rows = np.flatnonzero(episode == k)
        rows = rows[np.argsort(frame[rows])]
        if int(task_index[rows[0]]) not in texts:
            raise LilaError(f"{folder}: episode {int(k)} has task_index {int(task_index[rows[0]])}, which "
                            "meta/tasks.parquet does not hold")
        text = texts[int(task_index[rows[0]])]
        if len(rows) < 2 or not np.all(np.isfinite(state[rows])):
            raise LilaError(f"{folder}: episode {int(k)} needs at least 2 finite joint states ({len(rows)} rows)")
        meta = extra.get(int(k), {})
        utterances = list(meta.get("lila/utterances") or [text])
        toggles = gripper_toggles(closed[rows]) if closed is not None else np.zeros(0, dtype=np.int64)
        demos.append(Demo(task=str(meta.get("lila/task") or _slug(text)), q=state[rows], utterances=utterances,
                          gripper=toggles, style="lerobot"))
    joint_range = read_joint_range(info.get("lila") or {}, info_path, state.shape[1])
    return Dataset(demos=demos, data_hz=fps, joint_range=joint_range)
