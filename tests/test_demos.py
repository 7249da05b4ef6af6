"""`lila demos` writes each kept demonstration as it is verified, in parallel workers, and resumes."""
from __future__ import annotations

import json

import numpy as np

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


def test_demos_to_the_expert_s_last_waypoint_and_from_varied_start_postures(cli, tmp_path):
    """--until done records past the scored pour to the cup turned upright again; --set robot.reset_noise
    starts each demonstration off the home pose (the same one for the same seed)."""
    args = ("lila", "demos", "--scene", "breakfast", "--tasks", "pour-cereal", "--per-task", "1", "--seed", "0")
    cut = cli(*args, "--out", str(tmp_path / "cut"), timeout=600)
    whole = cli(*args, "--until", "done", "--set", "robot.reset_noise=0.1", "--out", str(tmp_path / "whole"),
                timeout=600)
    assert cut.returncode == 0 and whole.returncode == 0, cut.stderr + whole.stderr
    short, full = Dataset.load(tmp_path / "cut").demos[0], Dataset.load(tmp_path / "whole").demos[0]
    assert len(full.q) > len(short.q) + 20  # the turn back and the linger after it
    assert not np.allclose(full.q[0], short.q[0], atol=0.02)  # started off home
    from lila_core.assemble import robot_and_scene
    from lila_core.plugins import registry

    robot, _, _ = robot_and_scene(registry(), "breakfast", None)
    try:
        def tilt(demo):  # how far the hand ends turned from the way it held the cup when it closed on it
            a, b = robot.forward(demo.q[-1])[3:7], robot.forward(demo.q[int(demo.gripper[0])])[3:7]
            return 2 * np.arccos(min(1.0, abs(float(np.dot(a, b)))))
        assert tilt(full) < 0.3 < tilt(short)  # upright again; the cut one ends tipped
    finally:
        robot.close()
    bad = cli("lila", "demos", "--scene", "breakfast", "--set", "robot.type=cross2d", "--out", str(tmp_path / "x"))
    assert bad.returncode == 2 and "robot.KEY=VALUE" in bad.stderr


def test_a_person_s_demonstrations_are_the_stretches_between_resets(cli, tmp_path):
    """`lila demos --input`: a replayed person drives the end-effector baseline (the default controller); each
    stretch between resets is one demonstration with the instruction as its words, the homing after a reset left
    out, a stretch that barely moved not kept; the dataset carries the arm's joint range and trains."""
    from conftest import write_trace

    lines, t = [], 0.0
    for k, axes in enumerate([[0.6, 0.3], [0.0, 0.0], [-0.5, 0.4]]):  # the middle stretch: the stick left alone
        for i in range(40):
            lines.append({"t": round(t, 2), "axes": axes, **({"events": ["reset"]} if k and not i else {})})
            t += 0.05
    trace = write_trace(tmp_path / "t.jsonl", lines)
    args = ("lila", "demos", "--robot", "panda-bullet", "--input", "replay", "--set", f"input.path={trace}",
            "--set", "session.fast=true", "--task", "pick-banana", "--instruction", "grab the banana",
            "--duration", "6", "--out", str(tmp_path / "d"), "--json")
    res = cli(*args, "--log", str(tmp_path / "s"))
    assert res.returncode == 0, res.stderr
    report = json.loads(res.stdout)
    assert (report["kept"], report["skipped"]) == (2, 1) and report["session_dir"] == str(tmp_path / "s")
    data = Dataset.load(tmp_path / "d")
    assert [d.utterances for d in data.demos] == [["grab the banana"]] * 2
    assert {d.style for d in data.demos} == {"person"} and data.joint_range is not None
    steps = [json.loads(line) for line in (tmp_path / "s" / "steps.jsonl").read_text().splitlines()]
    driven = [r for r in steps if not r.get("auto") and not r.get("ramp")]
    assert sum(len(d.q) for d in data.demos) == len(driven) - 40  # all the person drove, but the still stretch
    assert np.allclose(data.demos[0].q[0], steps[0]["q"])

    again = cli(*args, "--log", str(tmp_path / "s2"))  # the folder holds a dataset: --resume adds to it
    assert again.returncode == 2 and "--resume" in again.stderr
    assert cli("lila", "demos", "--input", "replay", "--out", str(tmp_path / "e")).returncode == 2  # no --task
    model = cli("lila", "train", "--data", str(tmp_path / "d"), "--epochs", "1", "--group-size", "32",
                "--out", str(tmp_path / "m"))
    assert model.returncode == 0, model.stderr
