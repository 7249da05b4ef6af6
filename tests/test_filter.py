"""Algorithm 1 on crowd annotations: the real kept workers plus noisy ones, and the authors' own filtering."""
from __future__ import annotations

import json

import pytest
from conftest import LILA_DATA, ROOT

from lila_core.annotations import from_release_text, read

FULL = LILA_DATA / "full-annotations.txt"
FILTERED = LILA_DATA / "filtered.txt"  # the release's attachments/filtered.txt, where provided
needs_data = pytest.mark.skipif(not FULL.is_file(), reason="real crowd annotations not present")


def test_release_text_format(tmp_path):
    path = tmp_path / "a.txt"
    path.write_text("Pick Banana\n\nput the banana in\ngrab banana\n\nPour Cup\n\npour it\npour the cup\n")
    rows = from_release_text(path)
    assert [(r.worker, r.task) for r in rows] == [("w01", "pick-banana"), ("w02", "pick-banana"),
                                                  ("w01", "pour-coffee"), ("w02", "pour-coffee")]
    assert read(path) == rows


def _crowd(tmp_path, extra: list[dict]):
    rows = [{"worker": r.worker, "task": r.task, "utterance": r.utterance} for r in from_release_text(FULL)]
    path = tmp_path / "crowd.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows + extra))
    return path, rows


@needs_data
def test_noisy_workers_are_removed(cli, tmp_path):
    noisy = [json.loads(line) for line in (ROOT / "tests" / "data" / "noisy-workers.jsonl").read_text().splitlines()]
    path, rows = _crowd(tmp_path, noisy)
    assert len({r["worker"] for r in rows}) == 15
    res = cli("lila", "filter-annotations", str(path), "--keep-workers", "15", "--json", timeout=300)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["removed_workers"] == sorted({r["worker"] for r in noisy})
    assert max(out["scores"][w] for w in out["kept_workers"]) < min(out["scores"][w] for w in out["removed_workers"])
    kept = cli("lila", "filter-annotations", str(path), "--keep-workers", "15", timeout=300)
    kept_rows = [json.loads(line) for line in kept.stdout.splitlines()]
    assert len(kept_rows) == 75 and all(r["worker"].startswith("w") for r in kept_rows)


@pytest.mark.skipif(not FILTERED.is_file(), reason="the release's filtered.txt is not in ../shared/lila-data")
def test_recovers_the_workers_the_authors_filtered(cli, tmp_path):
    """filtered.txt holds, per video, one line per filtered worker (10) in worker order; videos 1-3 and 6-7 are
    the five tasks (4-5 show a spoon task outside the release)."""
    lines = [line for line in FILTERED.read_text().splitlines() if line.strip()]
    per_video = 10
    videos = {0: "pick-fruit-basket", 1: "pick-banana", 2: "pick-cereal", 5: "pour-cereal", 6: "pour-coffee"}
    extra = [{"worker": f"f{j + 1:02d}", "task": task, "utterance": lines[v * per_video + j]}
             for v, task in videos.items() for j in range(per_video)]
    path, _ = _crowd(tmp_path, extra)
    res = cli("lila", "filter-annotations", str(path), "--keep-workers", "15", "--json", timeout=300)
    assert json.loads(res.stdout)["removed_workers"] == [f"f{j + 1:02d}" for j in range(per_video)]
