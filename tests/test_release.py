"""Import of the original release: the real data when present, and a malicious pickle that must not run."""
from __future__ import annotations

import json
import os
import pickle

import numpy as np
import pytest
from conftest import LILA_DATA
from lila_data.release import UnsafePickle, import_release, load_arrays_pickle

from lila_core import LilaError
from lila_core.datasets import Dataset, Demo

REAL = LILA_DATA / "lila-demonstrations-mturk"
needs_data = pytest.mark.skipif(not REAL.is_dir(), reason="real LILA release not present")


class Exploit:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_malicious_pickle_is_refused_not_run(tmp_path):
    marker = tmp_path / "pwned"
    payload = pickle.dumps([[np.zeros(21), Exploit(marker)]])
    with pytest.raises(UnsafePickle, match="posix.system|os.system|refused"):
        load_arrays_pickle(payload)
    assert not marker.exists()


def test_malicious_release_via_cli(cli, tmp_path):
    src = tmp_path / "release"
    src.mkdir()
    marker = tmp_path / "pwned"
    (src / "pick-banana.pkl").write_bytes(pickle.dumps([[np.zeros(21), Exploit(marker)]]))
    (src / "pick-banana.jsonl").write_text('{"id": 0, "language": ["x"]}\n')
    res = cli("lila", "import-lila", str(src), "--out", str(tmp_path / "out"))
    assert res.returncode == 1 and "refused to load" in res.stderr and "Traceback" not in res.stderr
    assert not marker.exists() and not (tmp_path / "out").exists()


def test_corrupt_and_mismatched_release(tmp_path):
    src = tmp_path / "r"
    src.mkdir()
    (src / "pour-cup.pkl").write_bytes(b"\x80\x03not really")
    (src / "pour-cup.jsonl").write_text("")
    with pytest.raises(LilaError, match="corrupt pickle"):
        import_release(src)
    (src / "pour-cup.pkl").write_bytes(pickle.dumps([[np.zeros(21), np.ones(21)]]))
    with pytest.raises(LilaError, match="1 demonstrations but pour-cup.jsonl has 0"):
        import_release(src)


def test_grip_markers_and_states(tmp_path):
    src = tmp_path / "r"
    src.mkdir()
    rows = [np.concatenate([np.full(7, i * 0.1), np.full(7, 1.0), np.zeros(7)]) for i in range(5)]
    (src / "pick-cereal.pkl").write_bytes(pickle.dumps([[rows[0], rows[1], "<GRIP>", rows[2], rows[3], "<GRIP>",
                                                         rows[4]]]))
    (src / "pick-cereal.jsonl").write_text(json.dumps({"id": 0, "language": ["grab the bowl"]}) + "\n")
    ds = import_release(src)
    demo = ds.demos[0]
    assert demo.task == "pick-cereal" and demo.q.shape == (5, 7) and demo.gripper.tolist() == [2, 4]
    # the release is a dataset format the data plugin registers: Dataset.load reads the folder as it is
    direct = Dataset.load(src).demos[0]
    assert np.array_equal(direct.q, demo.q) and direct.utterances == ["grab the bowl"]
    assert demo.utterances == ["grab the bowl"] and abs(ds.data_hz - 10.0) < 1e-6  # dq 1.0 over steps of 0.1


def test_a_folder_no_format_reads_is_refused_naming_the_formats(tmp_path):
    (tmp_path / "notes.txt").write_text("not demonstrations")
    with pytest.raises(LilaError, match="no installed format reads it: lerobot, lila-release"):
        Dataset.load(tmp_path)
    (tmp_path / "broken.pkl").write_bytes(b"\x80\x03not really")  # the release's format, broken: said so
    (tmp_path / "broken.jsonl").write_text("")
    with pytest.raises(LilaError, match="broken.pkl: corrupt pickle"):
        Dataset.load(tmp_path)


def test_dataset_roundtrip_and_errors(tmp_path):
    ds = Dataset([Demo("up", np.random.default_rng(0).normal(size=(10, 2)), ["go up"], gripper=np.array([3]))], 20.0)
    ds.save(tmp_path / "d")
    back = Dataset.load(tmp_path / "d")
    assert np.allclose(back.demos[0].q, ds.demos[0].q) and back.demos[0].gripper.tolist() == [3]
    (tmp_path / "d" / "up-000.npz").write_bytes(b"garbage")
    with pytest.raises(LilaError, match="demo 0"):
        Dataset.load(tmp_path / "d")
    with pytest.raises(LilaError, match="not a dataset"):
        Dataset.load(tmp_path)
    with pytest.raises(LilaError, match="not a dataset: no such folder"):
        Dataset.load(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "index.json").write_text("{}")
    with pytest.raises(LilaError, match='no "format" field'):
        Dataset.load(tmp_path / "empty")


@needs_data
def test_real_release_imports(cli, tmp_path):
    res = cli("lila", "import-lila", str(REAL), "--out", str(tmp_path / "lila"), "--style", "lila", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["tasks"] == {t: 15 for t in ("pick-banana", "pick-cereal", "pick-fruit-basket", "pour-cereal",
                                            "pour-coffee")}
    assert 20000 < out["states"] < 30000 and 8 < out["data_hz"] < 12
    ds = Dataset.load(tmp_path / "lila")
    assert all(len(d.utterances) == 15 and d.q.shape[1] == 7 for d in ds.demos)
    assert sum(len(d.gripper) for d in ds.demos) >= 75  # every demonstration grasps at least once


@needs_data
def test_real_release_trains(cli, tmp_path):
    """One epoch of the LILA recipe on the real demonstrations (the speed itself is `lila bench train`)."""
    assert cli("lila", "import-lila", str(REAL), "--out", str(tmp_path / "lila")).returncode == 0
    res = cli("lila", "train", "--data", str(tmp_path / "lila"), "--arch", "lila", "--epochs", "1", "--seed", "0",
              "--out", str(tmp_path / "model"), "--json", timeout=600)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["samples_per_epoch"] > 3_000_000 and out["epochs"] == 1
    assert 0 < out["val_loss"] < 5e-3 and out["samples_per_s"] > 0
    meta = json.loads((tmp_path / "model" / "model.json").read_text())
    assert meta["arch"] == "lila" and len(set(meta["bank"]["tasks"])) == 5 and meta["state_dim"] == 7
