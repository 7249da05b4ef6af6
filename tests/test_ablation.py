"""`lila ablation` end to end on the cross toy: subsets, trainings through `lila train`, studies, the plot."""
from __future__ import annotations

import json

import pytest

pytestmark = pytest.mark.slow


def test_ablation_on_the_cross(cli, tmp_path):
    demos = cli("lila", "demos", "--scene", "cross", "--per-task", "4", "--out", str(tmp_path / "d"))
    assert demos.returncode == 0, demos.stderr
    res = cli("lila", "ablation", "--scene", "cross", "--lila-demos", str(tmp_path / "d"), "--il-demos",
              str(tmp_path / "d"), "--demos", "2,4", "--rounds", "2", "--epochs", "1", "--users", "1",
              "--max-seconds", "4", "--out", str(tmp_path / "a"), "--json", timeout=600)
    assert res.returncode == 0, res.stderr
    rows = json.loads(res.stdout)
    assert {(r["method"], r["demos"], r["rounds"]) for r in rows} == {
        (m, n, 2) for m in ("lila", "imitation") for n in (2, 4)}
    assert all(0.0 <= r["complete"] <= 1.0 for r in rows)
    assert (tmp_path / "a" / "ablation.png").stat().st_size > 10_000
    bad = cli("lila", "ablation", "--lila-demos", "x", "--il-demos", "y", "--demos", "ten", "--out", str(tmp_path))
    assert bad.returncode == 2 and "--demos" in bad.stderr
