"""The study's statistics against values worked by hand: Wilson intervals, Holm's correction, the rank-biserial
effect size, and time to complete with failures at the limit; and how a study says its progress."""
from __future__ import annotations

import logging

import numpy as np
import pytest
from lila_study.metrics import holm, rank_biserial, wilson_interval
from lila_study.study import Episode, _map, aggregate


def test_wilson_intervals_hold_at_the_ends():
    assert wilson_interval(0, 10) == (0.0, pytest.approx(0.2775, abs=1e-4))  # never [0, 0] for 0 of 10
    assert wilson_interval(10, 10) == (pytest.approx(0.7225, abs=1e-4), 1.0)
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)


def test_holm_steps_down_and_keeps_order():
    assert holm([0.01, 0.04, None, 0.03]) == [pytest.approx(0.03), pytest.approx(0.06), None, pytest.approx(0.06)]
    assert holm([0.5, 0.9]) == [pytest.approx(1.0), pytest.approx(1.0)]  # never below a smaller p's


def test_rank_biserial_is_the_signed_share_of_rank_sums():
    assert rank_biserial(np.array([1, 1, 1, 0.5]), np.array([0, 0, 0, 0.5])) == 1.0
    assert rank_biserial(np.array([0.0, 1.0]), np.array([1.0, 0.0])) == 0.0
    assert rank_biserial(np.array([0.0, 0.0, 0.3]), np.array([0.1, 0.2, 0.0])) == pytest.approx((3 - 3) / 6)


def _episode(method: str, task: str, complete: bool, time_s: float) -> Episode:
    return Episode(method, 0, task, None, 0, {"complete": complete}, time_s, 0.0, 0.0, None, np.zeros((1, 3)))


def test_time_to_complete_counts_failures_at_the_limit():
    episodes = [_episode("a", "t", True, 10.0), _episode("a", "t", False, 60.0), _episode("a", "u", True, 20.0)]
    out = aggregate(episodes, ("complete",))["methods"]["a"]
    assert out["time_s"] == pytest.approx(30.0) and out["time_s_completed_only"] == pytest.approx(15.0)
    assert out["time_s_median_per_task"] == {"t": pytest.approx(35.0), "u": pytest.approx(20.0)}
    assert out["complete_ci95"][0] < 2 / 3 < out["complete_ci95"][1]


def test_a_study_away_from_a_terminal_logs_its_progress_by_tenths(caplog, monkeypatch):
    """In the background (stderr not a terminal) the progress bar is off, so every tenth of the jobs (rounded
    down: 2 of 25) and the last is a log line instead; the results keep the jobs' order."""
    import io
    import sys

    monkeypatch.setattr(sys, "stderr", io.StringIO())
    with caplog.at_level(logging.INFO, logger="lila.study"):
        out = _map(lambda x: x * x, [(i,) for i in range(25)], None, "episodes", "ep")
    assert out == [i * i for i in range(25)]
    lines = [r.getMessage() for r in caplog.records if r.name == "lila.study"]
    assert lines[0] == "episodes: 2 of 25 done" and lines[-1] == "episodes: 25 of 25 done"
    assert len(lines) == 13  # every second job of 25, and the last


@pytest.mark.parametrize("complete", [1.0, 0.5])
def test_the_summary_says_failures_count_at_the_limit_only_where_there_are_some(capsys, complete):
    from lila_study.commands import _print

    method = {"subtasks": {"reach": 1.0, "complete": complete}, "time_s": 12.5, "jerk_input": 0.1, "jerk_ee": 0.2,
              "episodes": 2}
    _print({"operator": "the simulated person", "methods": {"direct": method}})
    line = capsys.readouterr().out.splitlines()[-1]
    assert "time 12.5 s" in line and ("failures at the limit" in line) is (complete < 1), line
