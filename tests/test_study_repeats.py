"""Studies repeat bit for bit: an episode is a pure function of (method, model, user, task, seed), with a world
and a controller of its own, so the same study twice, in one process or a pool, and one episode run after
different earlier ones, give identical step logs."""
from __future__ import annotations

import numpy as np
import pytest
from lila_study.study import Method, Plan, _start, episode, practice, run_study

pytestmark = pytest.mark.slow


def _plan(tasks: tuple[str, ...]) -> Plan:
    return Plan(scene="breakfast", robot=None, methods=(Method.parse("lila"), Method.parse("endeff")), users=1,
                seed=3, max_s=4.0, user_config=(("practice_s", 6.0),), tasks=tasks)


def test_an_episode_does_not_depend_on_what_ran_before_it():
    plan = _plan(("pick-banana", "pour-coffee"))
    _start(plan)
    learned, _ = practice(0, 0)  # what the user learned practising LILA: the same whatever ran before
    alone = episode(0, 0, 1, learned)  # LILA, pour-coffee, in a fresh process state
    episode(1, 0, 0, practice(1, 0)[0])  # an end-effector pick, then a LILA pick ...
    episode(0, 0, 0, learned)
    again, _ = practice(0, 0)
    assert learned["memory"] and set(learned["memory"]) == set(again["memory"])
    assert learned["presses"] == again["presses"] and learned["tried"] == again["tried"]
    assert all(np.array_equal(a, b) for key in learned["memory"]
               for a, b in zip(learned["memory"][key], again["memory"][key]))
    after = episode(0, 0, 1, again)  # ... and the same pour again
    assert alone.log_hash and after.log_hash == alone.log_hash
    assert after.trajectory.tobytes() == alone.trajectory.tobytes()


def test_the_same_study_twice_and_in_a_pool_gives_the_same_episodes():
    plan = _plan(("pick-banana", "pick-cereal"))
    here = run_study(plan, workers=1)
    pool = run_study(plan, workers=2)
    assert [e.log_hash for e in here] == [e.log_hash for e in pool]
    assert [(e.method, e.task) for e in here] == [("lila", "pick-banana"), ("lila", "pick-cereal"),
                                                  ("endeff", "pick-banana"), ("endeff", "pick-cereal")]
    same = lambda e: {k: v for k, v in e.as_json().items() if k != "overruns"}  # noqa: E731 (load-dependent)
    assert [same(e) for e in here] == [same(e) for e in pool]
