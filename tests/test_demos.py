"""`lila demos` writes each kept demonstration as it is verified, in parallel workers, and resumes."""
from __future__ import annotations

import json

from lila_core.datasets import Dataset


def test_demos_are_written_as_recorded_and_a_run_resumes(cli, tmp_path):
    out = tmp_path / "cross"
    first = cli("lila", "demos", "--scene", "cross", "--per-task", "2", "--workers", "2", "--out", str(out), "--json")
    assert first.returncode == 0, first.stderr
    assert len(Dataset.load(out).demos) == 8
    again = cli("lila", "demos", "--scene", "cross", "--per-task", "3", "--out", str(out))
    assert again.returncode == 2 and "--resume" in again.stderr  # never overwrites a dataset
    more = cli("lila", "demos", "--scene", "cross", "--per-task", "3", "--resume", "--out", str(out), "--json")
    assert more.returncode == 0, more.stderr
    report = json.loads(more.stdout)["tasks"]
    assert all(r["kept"] == 3 for r in report.values())
    index = json.loads((out / "index.json").read_text())
    seeds = [d["seed"] for d in index["demos"]]
    assert len(seeds) == len(set(seeds)) == 12  # resumed with new seeds, none recorded twice
    assert all(index["progress"][task]["attempted"] >= 3 for task in report)
