"""A study on Ray gives the same episodes as the local pool: a local Ray instance is started for the test."""
from __future__ import annotations

import pytest
from lila_study.study import Method, Plan, run_study

ray = pytest.importorskip("ray", reason="Ray is an optional extra (pip install 'lila[ray]')")
pytestmark = pytest.mark.slow


def test_a_small_study_on_ray_equals_the_pool():
    plan = Plan(scene="breakfast", robot=None, methods=(Method.parse("lila"), Method.parse("endeff")), users=1,
                seed=5, max_s=3.0, user_config=(("practice_s", 4.0),), tasks=("pick-banana",))
    pool = run_study(plan, workers=2)
    on_ray = run_study(plan, workers=2, executor="ray")
    assert not ray.is_initialized()  # the instance it started is shut down
    assert [e.log_hash for e in on_ray] == [e.log_hash for e in pool] and all(e.log_hash for e in pool)
    assert [(e.method, e.task, e.time_s) for e in on_ray] == [(e.method, e.task, e.time_s) for e in pool]
