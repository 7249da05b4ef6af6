"""Verdicts across persons, against episodes made by hand: robust only where a comparison differs the same way
under every operator and every pairing of the two methods' models points that way; the ceiling apart."""
from __future__ import annotations

import json
import shutil

import numpy as np
from lila_study.study import Episode
from lila_study.verdicts import markdown, rows


def _episodes(rates: dict[tuple[str, int], float], users: int = 10) -> list[Episode]:
    """Per (method, model): that share of each user's two episodes complete (rounded to whole episodes), the
    same for every user; input jerk 1.0 everywhere."""
    out = []
    for (method, model), rate in rates.items():
        done = round(2 * rate)
        for user in range(users):
            for k in range(2):
                out.append(Episode(method, user, f"t{k}", None, 0, {"complete": k < done}, 10.0, 1.0, 1.0, None,
                                   np.zeros((1, 3)), model=model))
    return out




def test_a_comparison_that_holds_under_every_person_and_seed_is_robust():
    persons = {p: _episodes({("a", 0): 1.0, ("b", 0): 0.0, ("b", 1): 0.0}) for p in ("practised", "novice", "oracle")}
    [complete, _] = rows(persons, ["a", "b"])
    assert complete["measure"] == "complete" and complete["robust"]
    assert all(u["differs"] and u["direction"] == 1 and u["seeds_agree"] for u in complete["under"].values())


def test_a_seed_that_points_the_other_way_is_not_robust():
    persons = {p: _episodes({("a", 0): 1.0, ("a", 1): 0.5, ("b", 0): 0.0, ("b", 1): 1.0})
               for p in ("practised", "novice")}
    [complete, _] = rows(persons, ["a", "b"])
    # pooled: a 75 %, b 50 % for every user -> differs; but a's second model is below b's second model
    assert all(u["differs"] and not u["seeds_agree"] for u in complete["under"].values())
    assert not complete["robust"]


def test_what_holds_for_the_persons_but_not_the_ceiling_is_said_so():
    persons = {"practised": _episodes({("a", 0): 1.0, ("b", 0): 0.0}),
               "novice": _episodes({("a", 0): 1.0, ("b", 0): 0.0}),
               "oracle": _episodes({("a", 0): 1.0, ("b", 0): 1.0})}
    [complete, jerk] = rows(persons, ["a", "b"])
    assert not complete["robust"] and complete["people_only"]
    assert not complete["under"]["oracle"]["differs"]
    assert not jerk["robust"] and not jerk["people_only"]  # the same jerk everywhere: no difference
    text = markdown([complete, jerk], list(persons), "lila study …")
    assert "oracle (a ceiling)" in text and "holds for the persons, not under the ceiling" in text


def test_methods_with_different_numbers_of_models_are_compared_pair_by_pair():
    persons = {"practised": _episodes({("a", 0): 1.0, ("a", 1): 1.0, ("a", 2): 0.5, ("b", 0): 0.0, ("b", 1): 0.5})}
    [complete, _] = rows(persons, ["a", "b"])
    # a's third model (50 %) against b's second (50 %): no direction, so not every pairing points a's way
    assert complete["under"]["practised"]["differs"] and not complete["under"]["practised"]["seeds_agree"]


def test_lila_study_persons_writes_each_operator_and_the_verdicts_and_resumes(cli, tmp_path):
    study = ("lila", "study", "--scene", "cross", "--method", "direct", "--method", "again:direct", "--users", "2",
             "--tasks", "up,left", "--max-seconds", "1", "--user", "practice_s=1", "--persons", "practised,oracle",
             "--workers", "1", "--out", str(tmp_path), "--json")
    res = cli(*study)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert set(out["persons"]) == {"practised", "oracle"} and out["persons"]["oracle"]["operator"].startswith("oracle")
    assert [(v["against"], v["measure"]) for v in out["verdicts"]] == [("again", "complete"), ("again", "jerk_input")]
    assert not any(v["robust"] for v in out["verdicts"])  # the same controller twice: nothing differs
    for person in ("practised", "oracle"):
        assert (tmp_path / person / "report.md").is_file() and (tmp_path / person / "episodes.jsonl").is_file()
    assert "# Verdicts across persons" in (tmp_path / "report.md").read_text()
    # finished: both read back, by their plan.json; a changed command is another study, never mixed in
    same = cli(*study, "--resume")
    assert same.returncode == 0 and same.stderr.count(": read back") == 2, same.stderr
    assert json.loads(same.stdout)["verdicts"] == out["verdicts"]
    longer = cli(*study, "--resume", "--max-seconds", "2")
    assert longer.returncode == 2 and "plan.json differs" in longer.stderr and "in: max_s" in longer.stderr
    # stopped during the oracle's study, and the practised one from before plan.json: --resume runs the oracle only
    (tmp_path / "oracle" / "results.json").unlink()
    (tmp_path / "practised" / "plan.json").unlink()
    again = cli(*study, "--resume")
    assert again.returncode == 0, again.stderr
    assert f"{tmp_path / 'practised'}: read back" in again.stderr and "oracle: read back" not in again.stderr
    assert json.loads(again.stdout)["verdicts"] == out["verdicts"] and (tmp_path / "oracle" / "results.json").is_file()
    for change in (("--seed", "1"), ("--users", "3")):  # another study in the same folder is never mixed in
        other = cli(*study, "--resume", *change)
        assert other.returncode == 2 and f"{tmp_path / 'practised'} holds another study" in other.stderr, other.stderr
    shutil.copytree(tmp_path / "practised", tmp_path / "novice")  # the practised person's study, not the novice's
    swapped = cli(*study[:-6], "practised,novice", *study[-5:], "--resume")
    assert swapped.returncode == 2 and "another operator" in swapped.stderr, swapped.stderr
    bad = cli("lila", "study", "--scene", "cross", "--method", "direct", "--persons", "practised", "--user",
              "preset=novice")
    assert bad.returncode == 2 and "give the operators one way" in bad.stderr
