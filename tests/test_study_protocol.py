"""The study's protocols: every task once (the default), or the paper's (each user two tasks drawn at random,
the same for every method, two trials each), through the command line on the cross scene."""
from __future__ import annotations

import json

from lila_study.study import Method, Plan, trials


def _plan(protocol: str, users: int = 10) -> Plan:
    return Plan(scene="cross", robot=None, methods=(Method.parse("direct"),), users=users, seed=0, max_s=2.0,
                tasks=("up", "down", "left", "right"), protocol=protocol)


def test_every_task_once_is_the_default():
    assert trials(_plan("every-task", 3)) == [(u, t, 0) for u in range(3) for t in range(4)]
    assert Plan(scene="cross", robot=None, methods=(), users=1, seed=0, max_s=1.0).protocol == "every-task"


def test_the_paper_s_protocol_gives_each_user_two_tasks_twice_drawn_from_the_seed():
    episodes = trials(_plan("paper"))
    assert len(episodes) == 10 * 2 * 2
    drawn = {u: sorted({t for v, t, _ in episodes if v == u}) for u in range(10)}
    assert all(len(ts) == 2 for ts in drawn.values())  # two distinct tasks per user
    assert all(sorted(k for v, t, k in episodes if v == u and t == task) == [0, 1]
               for u, ts in drawn.items() for task in ts)  # two trials of each
    assert len({tuple(ts) for ts in drawn.values()}) > 1  # drawn per user, not one pair for all
    assert trials(_plan("paper")) == episodes  # from the seed: every method meets the same tasks


def test_lila_study_protocol_paper_runs_the_paper_s_design(cli, tmp_path):
    res = cli("lila", "study", "--scene", "cross", "--method", "direct", "--users", "2", "--protocol", "paper",
              "--max-seconds", "2", "--user", "practice_s=2", "--workers", "1", "--out", str(tmp_path), "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["protocol"]["name"] == "paper"
    lines = [json.loads(line) for line in (tmp_path / "episodes.jsonl").read_text().splitlines()]
    assert len(lines) == 8 and {e["trial"] for e in lines} == {0, 1}
    assert len({e["seed"] for e in lines}) == 8  # every trial its own layout
    assert "Protocol: paper (2 tasks drawn at random per user" in (tmp_path / "report.md").read_text()


def test_the_paper_s_practice_covers_the_two_drawn_tasks_in_equal_shares(cli, tmp_path):
    """Each user practises the tasks its episodes will ask, and only those, each an equal share."""
    res = cli("lila", "study", "--scene", "cross", "--method", "direct", "--users", "2", "--protocol", "paper",
              "--max-seconds", "1", "--user", "practice_s=6", "--workers", "1", "--out", str(tmp_path), "--json")
    assert res.returncode == 0, res.stderr
    lines = [json.loads(line) for line in (tmp_path / "episodes.jsonl").read_text().splitlines()]
    for user in (0, 1):
        mine = [e for e in lines if e["user"] == user]
        drawn = {e["task"] for e in mine}
        assert set(mine[0]["practice_s_by_task"]) == drawn
        assert all(abs(s - 3.0) <= 0.5 for s in mine[0]["practice_s_by_task"].values()), mine[0]
        assert {e["practice_place"] for e in mine} == {0, 1}


def test_a_study_s_worlds_set_from_the_command_line(cli, tmp_path):
    """--set scene.KEY=VALUE builds every episode's world with it, for every method alike: the results, the report
    and plan.json say so, --resume never mixes another study's worlds in (with plan.json or, for a folder written
    before it, by its results), and lila inspect --study reads the study's worlds back."""
    from lila_study.inspection import study_worlds

    base = ["lila", "study", "--scene", "cross", "--method", "direct", "--users", "2", "--max-seconds", "2",
            "--user", "practice_s=2", "--workers", "1", "--json"]
    usual = cli(*base)
    near = cli(*base, "--set", "scene.distance=0.05", "--out", str(tmp_path / "near"))
    assert usual.returncode == 0 and near.returncode == 0, usual.stderr + near.stderr
    # every goal 5 cm from the start, within the 0.1 that counts: complete at once (not so 1 away, the default)
    got, was = json.loads(near.stdout), json.loads(usual.stdout)
    assert got["methods"]["direct"]["subtasks"]["complete"] == 1.0
    assert got["methods"]["direct"]["time_s"] < was["methods"]["direct"]["time_s"]
    assert got["settings"] == {"robot": {}, "scene": {"distance": 0.05}} and "settings" not in was
    report = (tmp_path / "near" / "report.md").read_text()
    assert "Worlds set: scene.distance=0.05." in report
    assert "![control-space](control-space.png)" in report  # the study's picture of each control space, linked
    assert study_worlds(tmp_path / "near") == {"robot": {}, "scene": {"distance": 0.05}}
    assert study_worlds(tmp_path / "nothing-here") == {"robot": {}, "scene": {}}
    again = cli(*base, "--set", "scene.distance=0.05", "--out", str(tmp_path / "near"), "--resume")
    assert again.returncode == 0 and "read back" in again.stderr.lower(), again.stderr
    other = cli(*base, "--set", "scene.distance=0.04", "--out", str(tmp_path / "near"), "--resume")
    assert other.returncode == 2 and "another study" in other.stderr and "in: scene_config" in other.stderr
    (tmp_path / "near" / "plan.json").unlink()  # as a folder written before plan.json existed
    for sets, status in (([], 2), (["--set", "scene.distance=0.04"], 2), (["--set", "scene.distance=0.05"], 0)):
        res = cli(*base, *sets, "--out", str(tmp_path / "near"), "--resume")
        assert res.returncode == status and ("other worlds" in res.stderr) == (status == 2), res.stderr
    (tmp_path / "near" / "plan.json").write_text('[["scene"]]')  # JSON, but not a plan: damaged, said so
    res = cli(*base, "--set", "scene.distance=0.05", "--out", str(tmp_path / "near"), "--resume")
    assert res.returncode == 2 and "damaged study" in res.stderr and "Traceback" not in res.stderr, res.stderr
    for bad, said in (("scene.radius=-1", "radius"), ("scene.nope=1", "nope"), ("table.radius=1", "only robot.KEY")):
        res = cli(*base, "--set", bad)
        assert res.returncode == 2 and said in res.stderr and "Traceback" not in res.stderr, res.stderr


def test_practice_builds_its_worlds_from_the_study_s_settings():
    """A study's practice (as its episodes) builds every world with the plan's --set: a robot field set out of
    range fails the practice's own world, naming the field."""
    import dataclasses

    import pytest
    from lila_study.study import _start, _worker, practice

    from lila_core import ConfigError

    plan = Plan(scene="cross", robot=None, methods=(Method.parse("direct"),), users=1, seed=0, max_s=2.0,
                user_config=(("practice_s", 2.0),), tasks=("up",), robot_config=(("max_speed", -1.0),))
    try:
        _start(plan)
        with pytest.raises(ConfigError, match="max_speed"):
            practice(0, 0)
        _start(dataclasses.replace(plan, robot_config=(("max_speed", 2.0),)))
        _, done = practice(0, 0)
        assert done["practice_s_by_task"]  # it practised, in a world of the set robot
    finally:
        _worker.clear()  # this process is no study's worker after the test
