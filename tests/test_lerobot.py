"""LeRobot datasets out and in (plugins/lila_data/lerobot.py, `lila export`, docs/ecosystem.md): a round trip
through export and import keeps what LILA trains on; a session's export has its camera as video on LeRobot's
timestamps; and LeRobot's own LeRobotDataset loads an export (in a virtual environment of its own,
LILA_LEROBOT_PYTHON, which .ci/run makes: lerobot pins an older torch; skipped with the reason where it is not
there)."""
from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

pq = pytest.importorskip("pyarrow.parquet", reason="pyarrow is not installed (pip install -e '.[lerobot]')")

from conftest import read_steps, write_trace  # noqa: E402

from lila_core.datasets import Dataset, Demo  # noqa: E402


def _dataset(folder: Path) -> Dataset:
    rng = np.random.default_rng(0)
    demos = []
    for k, (task, words) in enumerate([("pick-banana", ["put the banana in the basket", "banana to the basket"]),
                                       ("pour-coffee", ["pour the coffee"]), ("pick-banana", ["grab the banana"])]):
        q = np.cumsum(rng.normal(0, 0.01, (30 + 5 * k, 7)), axis=0)
        demos.append(Demo(task=task, q=q, utterances=words, gripper=np.array([10, 20 + k]), style="lila"))
    data = Dataset(demos=demos, data_hz=20.0, joint_range=([-2.0] * 7, [2.0] * 7))
    data.save(folder)
    return data


def test_a_dataset_round_trips_through_lerobot_and_trains(cli, tmp_path):
    original = _dataset(tmp_path / "d")
    res = cli("lila", "export", "--format", "lerobot", str(tmp_path / "d"), str(tmp_path / "lr"), "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout) == {"out": str(tmp_path / "lr"), "episodes": 3, "frames": 105, "tasks": 3,
                                      "fps": 20, "video": False}
    info = json.loads((tmp_path / "lr" / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["total_frames"] == 105 and info["video_path"] is None
    table = pq.read_table(tmp_path / "lr" / "data" / "chunk-000" / "file-001.parquet")
    assert set(table.column_names) == {k for k, f in info["features"].items() if f["dtype"] != "video"}
    vector = table.schema.field("observation.state").type
    assert vector.list_size == 7 and str(vector.value_type) == "float"  # a fixed-size list of float32
    assert table.column("index").to_pylist()[0] == 30  # global: after episode 0's 30 frames
    stats = json.loads((tmp_path / "lr" / "meta" / "stats.json").read_text())
    assert stats["observation.state"]["count"] == [105] and len(stats["observation.state"]["q99"]) == 7

    back = Dataset.load(tmp_path / "lr")
    assert back.data_hz == 20.0 and back.joint_range == original.joint_range
    for a, b in zip(original.demos, back.demos):
        assert (a.task, a.utterances, list(a.gripper)) == (b.task, b.utterances, list(b.gripper))
        assert np.abs(a.q - b.q).max() < 1e-6  # float32 in the parquet
    again = cli("lila", "export", "--format", "lerobot", str(tmp_path / "d"), str(tmp_path / "lr"))
    assert again.returncode == 2 and "is not empty" in again.stderr
    model = cli("lila", "train", "--data", str(tmp_path / "lr"), "--epochs", "1", "--group-size", "32",
                "--out", str(tmp_path / "m"))
    assert model.returncode == 0, model.stderr


@pytest.mark.slow
def test_a_session_exports_with_its_camera_as_video_on_lerobot_s_timestamps(cli, tmp_path):
    av = pytest.importorskip("av", reason="PyAV is not installed (pip install -e '.[lerobot]')")
    lines = [{"t": round(i * 0.05, 2), "axes": [0.5, 0.2], **({"events": ["reset"]} if i == 30 else {})}
             for i in range(60)]
    trace = write_trace(tmp_path / "t.jsonl", lines)
    res = cli("lila-run", "--robot", "panda-bullet", "--input", "replay", "--set", f"input.path={trace}",
              "--instruction", "put the banana in the basket", "--fast", "--duration", "3", "--set",
              "log.picture_every_s=0.5", "--log", str(tmp_path / "s"))
    assert res.returncode == 0, res.stderr
    res = cli("lila", "export", "--format", "lerobot", str(tmp_path / "s"), str(tmp_path / "lr"), "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["video"] and json.loads(res.stdout)["episodes"] == 2  # cut at the reset
    steps = [r for r in read_steps(tmp_path / "s") if not r.get("ramp")]
    table = pq.read_table(tmp_path / "lr" / "data" / "chunk-000" / "file-000.parquet")
    video = tmp_path / "lr" / "videos" / "observation.images.camera" / "chunk-000" / "file-000.mp4"
    with av.open(str(video)) as container:
        times = [frame.time for frame in container.decode(video=0)]
    assert len(times) == table.num_rows and max(abs(t - i / 20) for i, t in enumerate(times)) < 1e-4
    first = table.to_pylist()[5]
    assert np.allclose(first["action"], steps[5]["cmd_safe"], atol=1e-6)  # what passed the filter
    assert np.allclose(first["observation.state"], steps[5]["q"], atol=1e-6)


def test_lerobot_s_own_reader_loads_an_export(cli, tmp_path):
    python = os.environ.get("LILA_LEROBOT_PYTHON")
    if not python:
        pytest.skip("no lerobot: .ci/run installs it in a virtual environment of its own (LILA_LEROBOT_PYTHON); "
                    "docs/ecosystem.md says how")
    _dataset(tmp_path / "d")
    assert cli("lila", "export", "--format", "lerobot", str(tmp_path / "d"), str(tmp_path / "lr")).returncode == 0
    from conftest import ROOT

    # docs/ecosystem.md's LeRobot snippet, as written, on this export; then what it loaded
    snippet = re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "ecosystem.md").read_text(), re.S)[1]
    assert "LeRobotDataset(" in snippet
    script = (
        "import sys\n" + snippet.replace('"out/breakfast-lerobot"', "sys.argv[1]") + "import json\n"
        "item = ds[31]\n"
        "print(json.dumps({'len': len(ds), 'episodes': ds.num_episodes, 'fps': ds.fps, 'task': item['task'],\n"
        "                  'episode': int(item['episode_index']), 'frame': int(item['frame_index']),\n"
        "                  'state': [float(x) for x in item['observation.state']]}))\n")
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1",
           "HF_DATASETS_CACHE": str(tmp_path / "cache")}
    env.pop("LEROBOT_HOME", None)
    res = subprocess.run([python, "-c", script, str(tmp_path / "lr")], capture_output=True, text=True, env=env,
                         timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    got = json.loads(res.stdout.strip().splitlines()[-1])
    assert res.stdout.startswith("105 3 20 put the banana in the basket")  # the snippet's line: episode 0's words
    assert (got["len"], got["episodes"], got["fps"]) == (105, 3, 20)
    assert (got["episode"], got["frame"], got["task"]) == (1, 1, "pour the coffee")
    demo = Dataset.load(tmp_path / "d").demos[1]
    assert np.allclose(got["state"], demo.q[1], atol=1e-6)


def test_a_lerobot_dataset_from_elsewhere_reads_by_its_task_indices(tmp_path):
    """Not written here: two episodes in one data file, task indices 7 and 3 (not 0..N-1), no lila columns."""
    import pyarrow as pa

    root = tmp_path / "lr"
    (root / "data" / "chunk-000").mkdir(parents=True)
    (root / "meta" / "episodes" / "chunk-000").mkdir(parents=True)
    q = np.linspace(0, 1, 5 * 7).reshape(5, 7).astype(np.float32)
    state = pa.FixedSizeListArray.from_arrays(pa.array(q.ravel()), 7)
    pq.write_table(pa.table({"observation.state": state, "episode_index": pa.array([0, 0, 1, 1, 1], pa.int64()),
                             "frame_index": pa.array([0, 1, 0, 1, 2], pa.int64()),
                             "task_index": pa.array([7, 7, 3, 3, 3], pa.int64())}),
                   root / "data" / "chunk-000" / "file-000.parquet")
    pq.write_table(pa.table({"task_index": pa.array([3, 7], pa.int64()), "task": ["open the drawer", "wave"]}),
                   root / "meta" / "tasks.parquet")
    pq.write_table(pa.table({"episode_index": pa.array([0, 1], pa.int64())}),
                   root / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    (root / "meta" / "info.json").write_text(json.dumps({"codebase_version": "v3.0", "fps": 10, "features": {
        "observation.state": {"dtype": "float32", "shape": [7], "names": None}}}))
    data = Dataset.load(root)
    assert [d.utterances for d in data.demos] == [["wave"], ["open the drawer"]]
    assert [d.task for d in data.demos] == ["wave", "open-the-drawer"] and data.data_hz == 10.0
    assert np.allclose(data.demos[1].q, q[2:]) and data.joint_range is None
    (root / "meta" / "info.json").write_text(json.dumps({"codebase_version": "v2.1", "fps": 10, "features": {}}))
    with pytest.raises(Exception, match="LeRobot format v2.1; this reads v3.x"):
        Dataset.load(root)
