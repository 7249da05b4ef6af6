"""The paper's cross experiment (appendix, Figure 2) through the command line alone, end to end.

Demonstrations of the four cross tasks -> three models (no-language 1-DoF, LILA 1-DoF, no-language 2-DoF) ->
a simulated-user study. As in the paper: without language one axis cannot reach all four goals; with language,
or with a second axis, it can.
"""
from __future__ import annotations

import json

import pytest

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def cross(tmp_path_factory):  # type: ignore[no-untyped-def]
    """The experiment run once through the command line: (its folder, the study's methods)."""
    from conftest import run as cli

    tmp_path = tmp_path_factory.mktemp("cross")
    demos = cli("lila", "demos", "--scene", "cross", "--per-task", "12", "--seed", "0", "--out",
                str(tmp_path / "demos"), "--json")
    assert demos.returncode == 0, demos.stderr
    assert all(v["kept"] == 12 for v in json.loads(demos.stdout)["tasks"].values())
    models = {}
    # LILA twice (two training seeds): two models of one method, pooled by the study and reported each
    for label, arch, dim, seed in (("nolang-1", "nolang", 1, 0), ("lila-1", "lila", 1, 0), ("lila-1", "lila", 1, 1),
                                   ("nolang-2", "nolang", 2, 0)):
        out = tmp_path / f"{label}-{seed}"
        res = cli("lila", "train", "--data", str(tmp_path / "demos"), "--arch", arch, "--latent-dim", str(dim),
                  "--epochs", "4", "--seed", str(seed), "--out", str(out), "--json", timeout=300)
        assert res.returncode == 0, res.stderr
        models[f"{label}-{seed}"] = f"{label}:{arch}={out}"
    # the arm the demonstrations were recorded on travels with them into every model trained from them
    recorded = json.loads((tmp_path / "demos" / "index.json").read_text())["joint_range"]
    assert len(recorded["q_min"]) == 2 and all(a < b for a, b in zip(recorded["q_min"], recorded["q_max"]))
    assert json.loads((tmp_path / "lila-1-0" / "model.json").read_text())["joint_range"] == recorded
    methods = [a for m in models.values() for a in ("--method", m)]
    study = cli("lila", "study", "--scene", "cross", *methods, "--inspect",
                "--users", "3", "--seed", "0", "--max-seconds", "8", "--out", str(tmp_path / "study"), "--json",
                timeout=600)
    assert study.returncode == 0, study.stderr
    return tmp_path, json.loads(study.stdout)["methods"]


@pytest.mark.xfail(strict=True, raises=AssertionError,
                   reason="one axis without language reaches at most half the goals (the paper: a line through "
                          "two of the four); this test's 1-DoF no-language model (12 demonstrations per task, 4 "
                          "epochs, 3 users) completes 92 % (up 3/3, down 3/3, left 3/3, right 2/3, measured on "
                          "2026-12-23): its state-dependent curve bends through every goal")
def test_one_axis_without_language_reaches_at_most_half_the_goals(cross):
    _, methods = cross
    assert methods["nolang-1"]["subtasks"]["complete"] <= 0.5, methods["nolang-1"]["per_task"]


def test_cross_experiment(cli, cross):
    tmp_path, methods = cross
    # one axis without language reaches fewer goals than with it (the paper: half; docs/cross-experiment.md)
    assert methods["nolang-1"]["subtasks"]["complete"] < methods["lila-1"]["subtasks"]["complete"]
    assert methods["lila-1"]["subtasks"]["complete"] >= 0.95
    assert methods["nolang-2"]["subtasks"]["complete"] >= 0.95
    assert {k: m["episodes"] for k, m in methods.items()} == {"nolang-1": 12, "lila-1": 24, "nolang-2": 12}
    assert all(m["jerk_input"] >= 0 for m in methods.values())
    for picture in ("trajectories.png", "control-space.png", "subtasks.png", "time-jerk.png"):
        assert (tmp_path / "study" / picture).stat().st_size > 10_000
    results = json.loads((tmp_path / "study" / "results.json").read_text())
    assert results["operator"].startswith("the simulated person") and "overruns" not in results["methods"]["lila-1"]
    timing = json.loads((tmp_path / "study" / "timing.json").read_text())  # load-dependent: kept apart
    assert set(timing["overruns"]) == set(methods) and len(timing["episode_overruns"]) == 48
    assert 0 < timing["practice_and_episodes_s"] <= timing["with_report_s"], timing  # what a user waits for
    tests = {(t["against"], t["measure"]) for t in results["wilcoxon"]}
    assert ("lila-1", "complete") in tests and all(t["users"] == 3 for t in results["wilcoxon"])
    report = (tmp_path / "study" / "report.md").read_text()
    assert "| nolang-1 |" in report and "p (Wilcoxon)" in report
    # each of LILA's two models on its own, beside the pooled figure; the other methods have one each
    per_model = results["methods"]["lila-1"]["per_model"]
    assert sorted(per_model) == ["0", "1"] and per_model["1"]["model"].endswith("lila-1-1")
    assert (per_model["0"]["complete"] + per_model["1"]["complete"]) / 2 == pytest.approx(
        methods["lila-1"]["subtasks"]["complete"])
    assert results["methods"]["nolang-1"]["per_model"] == {} and "## Each model of a method" in report
    # each latent-action model's control space, at the study's own states and along the expert's path
    assert "## Control space (lila inspect)" in report and "**lila-1, at this study's states**" in report
    inspected = json.loads((tmp_path / "study" / "inspect-nolang-1.json").read_text())
    assert set(inspected) == {"expert", "study"} and set(inspected["study"]) == {"up", "down", "left", "right"}
    again = cli("lila", "inspect", str(tmp_path / "lila-1-0"), "--scene", "cross", "--study", str(tmp_path / "study"),
                "--method", "lila-1", "--layouts", "1", "--every", "1", "--json")
    assert again.returncode == 0, again.stderr
    written = json.loads((tmp_path / "study" / "inspect-lila-1.json").read_text())
    assert json.loads(again.stdout)["study"] == written["study"]
    page = (tmp_path / "study" / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= 3  # self-contained


def test_practice_reaches_every_task_for_every_method_in_equal_shares(cross):
    """The practice budget (180 s) is shared by every task the episodes ask, whatever the method: with and
    without language alike, each of the four tasks got a quarter, and every episode knows its task's place."""
    tmp_path, methods = cross
    for label, m in methods.items():
        users = ["0", "1", "2"] if label != "lila-1" else [f"{u}:{k}" for u in "012" for k in "01"]
        assert sorted(m["practice_s_by_task"]) == users, label  # every user practised (each of LILA's models)
        for user, by_task in m["practice_s_by_task"].items():
            assert sorted(by_task) == ["down", "left", "right", "up"], (label, user)
            assert all(abs(s - 45.0) <= 0.5 for s in by_task.values()), (label, user, by_task)
        assert sorted(m["complete_by_practice_place"]) == ["0", "1", "2", "3"], label
    lines = [json.loads(line) for line in (tmp_path / "study" / "episodes.jsonl").read_text().splitlines()]
    assert {e["practice_place"] for e in lines} == {0, 1, 2, 3}
