"""`lila inspect`: the control-space measurement, checked against controllers whose control space is known, and
through the command line on the bundled model."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import run
from lila_study import controlspace as cs
from lila_study.inspection import expert_path, measure_path

from lila_core import Command, Controller, Subgoal
from lila_core.assemble import robot_and_scene
from lila_core.plugins import registry

BUNDLED = Path(__file__).resolve().parents[1] / "robots" / "lila_panda_bullet" / "models"


def _matrix(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_a_flipped_grasp_is_half_a_turn_about_the_tool_axis():
    q = np.array([0.3, -0.5, 0.1, 0.8])
    q /= np.linalg.norm(q)
    half_turn = np.diag([-1.0, -1.0, 1.0])
    assert np.allclose(_matrix(cs.flipped(tuple(q))), _matrix(q) @ half_turn)
    goal = Subgoal("move", (0.0, 0.0, 0.0), tuple(q))
    pose = np.array([0.0, 0.0, 0.0, *cs.flipped(tuple(q))])
    assert cs.errors(pose, goal)[1] == pytest.approx(math.pi)
    assert cs.errors(pose, goal, symmetric=True)[1] == pytest.approx(0.0, abs=1e-6)


def test_the_rotation_error_turns_one_orientation_into_the_other():
    a, b = np.array([0.1, 0.7, -0.2, 0.6]), np.array([-0.4, 0.2, 0.5, 0.7])
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    r = cs.rotation_error(a, tuple(b))
    angle = np.linalg.norm(r)
    k = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]]) / angle
    turn = np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k
    assert np.allclose(turn @ _matrix(a), _matrix(b))


UP = (0.0, 0.0, 0.0, 1.0)
TILTED = (math.sin(1.1), 0.0, 0.0, math.cos(1.1))  # 2.2 rad about x


def _pour() -> list[Subgoal]:
    return [Subgoal("move", (0.5, 0.0, 0.3), UP), Subgoal("move", (0.5, 0.0, 0.2), UP),
            Subgoal("grasp", (0.5, 0.0, 0.2)),
            Subgoal("move", (0.5, 0.0, 0.35), UP), Subgoal("move", (0.5, 0.3, 0.3), UP),
            Subgoal("move", (0.5, 0.3, 0.3), TILTED), Subgoal("move", (0.5, 0.3, 0.3), UP)]


def test_waypoints_are_named_by_what_they_ask():
    assert cs.phases(_pour()) == ["approach", "align", "grasp", "lift", "carry", "tilt", "untilt"]
    place = _pour()[:5] + [Subgoal("move", (0.5, 0.3, 0.2), UP), Subgoal("release", (0.5, 0.3, 0.2)),
                           Subgoal("move", (0.5, 0.3, 0.3), UP)]
    assert cs.phases(place) == ["approach", "align", "grasp", "lift", "carry", "place", "release", "away"]


def test_progress_follows_a_pour_and_starts_again_after_a_drop():
    p = cs.Progress(_pour())
    pose = lambda xyz, q=UP: np.array([*xyz, *q])  # noqa: E731
    assert p.update(pose((0.2, 0.0, 0.4)), False) == 0
    assert p.update(pose((0.5, 0.0, 0.24)), False) == 1  # past half of the way down: aligning
    assert p.update(pose((0.5, 0.0, 0.24)), False) == 1  # an open gripper never passes the grasp
    assert p.update(pose((0.5, 0.0, 0.21)), True) == 3  # closed: lifting
    assert p.update(pose((0.5, 0.2, 0.33)), True) == 4  # past half of the way to the mug
    assert p.update(pose((0.5, 0.3, 0.3)), True) == 5  # at the mug: the tilt
    assert p.update(pose((0.5, 0.3, 0.3), UP), True) == 5  # not passed by being upright where the untilt ends
    nearly = (math.sin(0.95), 0.0, 0.0, math.cos(0.95))  # 0.3 rad short of the tilt, the hand 6 cm off
    assert p.update(pose((0.5, 0.36, 0.3), nearly), True) == 6
    assert p.update(pose((0.5, 0.3, 0.3), UP), True) is None
    again = cs.Progress(_pour())
    again.update(pose((0.5, 0.0, 0.21)), True)
    assert again.update(pose((0.5, 0.1, 0.3)), False) == 0  # dropped before the release: from the start


def test_a_carry_already_tilting_is_on_to_the_tilt():
    p = cs.Progress(_pour())
    p.update(np.array([0.5, 0.0, 0.21, *UP]), True)
    assert p.update(np.array([0.5, 0.2, 0.33, *UP]), True) == 4
    half = (math.sin(0.4), 0.0, 0.0, math.cos(0.4))
    assert p.update(np.array([0.5, 0.28, 0.31, *half]), True) == 5


class Stick(Controller):
    """Two axes that move the tool along world x and y at ``speed`` m/s (Jacobian pseudo-inverse), or nothing."""

    input_axes = 2
    mode = None

    def __init__(self, robot, speed: float):
        self.robot, self.speed = robot, speed

    def reset(self, state):
        pass

    def preview(self, state, frame, grounded):
        twist = np.zeros(6)
        twist[:2] = np.asarray(frame.axes[:2]) * self.speed
        return Command(joint_velocity=np.linalg.pinv(self.robot.jacobian(state.q)) @ twist)

    act = preview

    def preview_each(self, states, frames, grounded):
        return [self.preview(s, f, grounded) for s, f in zip(states, frames)]


@pytest.fixture(scope="module")
def panda():
    robot, scene, hz = robot_and_scene(registry(), "breakfast", None)
    yield robot, scene, hz
    robot.close()


def test_a_stick_that_moves_the_tool_reaches_a_goal_beside_it_and_one_that_does_not_is_stuck(panda):
    robot, scene, hz = panda
    state = robot.reset(0)
    pose = robot.forward(state.q)
    beside = Subgoal("move", (pose[0] + 0.2, pose[1] + 0.05, pose[2]), tuple(pose[3:7]))
    above = Subgoal("move", (pose[0], pose[1], pose[2] + 0.2), tuple(pose[3:7]))
    held = cs.inputs(2)
    limits = robot.limits()
    moves = cs.measure(robot, Stick(robot, 0.15), None, state, beside, "carry", held, limits)
    assert moves.reach > 0.9 and moves.coverage > 0.99
    assert moves.sigma[0] == pytest.approx(0.15, rel=0.05) and moves.sigma[1] == pytest.approx(0.15, rel=0.05)
    lifts = cs.measure(robot, Stick(robot, 0.15), None, state, above, "lift", held, limits)
    assert lifts.reach < cs.STUCK and lifts.coverage < 0.05  # the stick moves the tool in the plane only
    slow = cs.measure(robot, Stick(robot, 0.03), None, state, beside, "carry", held, limits)
    assert 0.1 < slow.reach < 0.4  # a quarter of the pace
    # what the path itself did in the next second, scored the same way: half the pace, or standing still
    half = np.array([[*(pose[:3] + np.array([0.06, 0.015, 0.0]) * k / 10), *pose[3:7]] for k in range(1, 11)])
    own = cs.measure(robot, Stick(robot, 0.15), None, state, beside, "carry", held, limits,
                     then=half)
    still = cs.measure(robot, Stick(robot, 0.15), None, state, beside, "carry", held, limits,
                       then=np.repeat(pose[None], 10, axis=0))
    assert own.own == pytest.approx(0.5, abs=0.05) and still.own == 0.0 and math.isnan(moves.own)
    assert cs.measure(robot, Stick(robot, 0.15), None, state, Subgoal("move", tuple(pose[:3]), tuple(pose[3:7])),
                      "carry", held, limits) is None  # at the goal: nothing to measure


def test_the_expert_path_passes_every_waypoint_of_a_pick(panda):
    robot, scene, hz = panda
    path = expert_path(robot, scene, "pick-banana", 3, hz)
    measured = measure_path(robot, scene, Stick(robot, 0.15), None, "pick-banana", 3, path, hz)
    assert {m.phase for m in measured} >= {"approach", "align", "lift", "carry", "place", "away"}


@pytest.mark.slow
def test_lila_inspect_measures_the_bundled_model(cli, tmp_path):
    res = cli("lila", "inspect", f"{BUNDLED}/lila", "--scene", "breakfast", "--tasks", "pick-banana,pour-coffee",
              "--layouts", "1", "--out", str(tmp_path), "--json", timeout=300)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    banana, coffee = out["expert"]["pick-banana"], out["expert"]["pour-coffee"]
    assert {"approach", "carry", "place"} <= set(banana) and "tilt" in coffee
    assert all(0 <= c["reach"] <= 1 and 0 <= c["stuck"] <= 1 and c["states"] > 0 for c in banana.values())
    assert banana["carry"]["sigma_min"] > 0 and banana["carry"]["condition"] >= 1
    assert json.loads((tmp_path / "inspect.json").read_text()) == out
    assert (tmp_path / "inspect.png").stat().st_size > 10_000
    text = cli("lila", "inspect", f"{BUNDLED}/lila", "--scene", "breakfast", "--tasks", "pick-banana", "--layouts",
               "1", timeout=300)
    assert text.returncode == 0 and "pick-banana" in text.stdout and "reach" in text.stdout
    # along a recorded demonstration, on the layout it was recorded on (--set scene.randomize), with its own
    # progress beside the stick's
    demos = tmp_path / "demos"
    rec = cli("lila", "demos", "--scene", "breakfast", "--tasks", "pick-banana", "--per-task", "1", "--style", "il",
              "--set", "scene.randomize=0.04", "--out", str(demos), timeout=300)
    assert rec.returncode == 0, rec.stderr
    along = cli("lila", "inspect", f"{BUNDLED}/lila", "--scene", "breakfast", "--demos", str(demos), "--json",
                timeout=300)
    assert along.returncode == 0, along.stderr
    measured = json.loads(along.stdout)["demos"]["pick-banana"]
    assert {"approach", "align", "lift", "carry", "place"} <= set(measured)
    assert all(0 <= c["own"] <= 1 for c in measured.values() if c["own"] is not None)
    assert measured["carry"]["own"] > 0.5  # the demonstration itself carries toward the basket


def test_models_rank_by_their_worst_task():
    """A model that is excellent on one task and folded on another ranks below one that is good on both: a
    model must serve every task. Reversibility counts negated; a missing stick_coverage counts 0."""
    from lila_study.inspection import rank

    def row(rev: float, rest: float = 0.9) -> dict:
        return {"all": {"reach": rest, "reversibility": rev, "consistency": rest, "alignment": rest,
                        "linearity": rest}}

    results = {"uneven": {"expert": {"a": row(-1.0, 1.0), "b": row(0.3)}, "stick_coverage": {"a": 1.0, "b": 1.0}},
               "even": {"expert": {"a": row(-0.8), "b": row(-0.8)}, "stick_coverage": {"a": 0.9, "b": 0.9}},
               "unrecorded": {"expert": {"a": row(-0.8), "b": row(-0.8)}, "stick_coverage": None}}
    ranked = rank(results, "expert")
    assert [r["model"] for r in ranked] == ["even", "unrecorded", "uneven"]
    assert ranked[0]["score"] == pytest.approx((0.9 * 4 + 0.8 + 0.9) / 6)
    assert ranked[2]["worst_task"] == "b" and ranked[2]["tasks"]["a"] == pytest.approx(1.0)


@pytest.mark.slow
def test_lila_inspect_gives_the_geometry_of_several_models_and_their_spread(cli, tmp_path):
    res = cli("lila", "inspect", f"{BUNDLED}/lila", f"{BUNDLED}/nolang", "--scene", "breakfast", "--tasks",
              "pick-banana", "--layouts", "1", "--out", str(tmp_path), "--json", timeout=300)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert set(out) == {"models", "spread", "ranking"} and len(out["models"]) == 2
    for arch in ("lila", "nolang"):  # the progress names the model it measures (it said "inspect" for each)
        assert f"inspect {BUNDLED}/{arch}: 1 of 1 done" in res.stderr, res.stderr
    assert sorted(r["model"] for r in out["ranking"]) == sorted(out["models"])
    assert out["ranking"][0]["score"] >= out["ranking"][1]["score"]
    for result in out["models"].values():
        whole = result["expert"]["pick-banana"]["all"]
        assert -1 <= whole["reversibility"] <= 1 and 0 <= whole["scaling"] <= 1 and whole["linearity"] <= 1
        assert whole["states"] == sum(c["states"] for p, c in result["expert"]["pick-banana"].items() if p != "all")
        coverage = result["stick_coverage"]  # None for models trained before lila train wrote latent_support
        assert coverage is None or (set(coverage) == {"pick-banana"} and all(0 <= c <= 1 for c in coverage.values()))
    rev = [r["expert"]["pick-banana"]["all"]["reversibility"] for r in out["models"].values()]
    spread = out["spread"]["expert"]["pick-banana"]["reversibility"]
    assert spread["models"] == 2 and spread["mean"] == pytest.approx(np.mean(rev))
    assert spread["sd"] == pytest.approx(np.std(rev, ddof=1))
    assert (tmp_path / "inspect-0.png").is_file() and (tmp_path / "inspect-1.png").is_file()
    twice = cli("lila", "inspect", f"{BUNDLED}/lila", f"{BUNDLED}/lila", "--scene", "breakfast")
    assert twice.returncode == 2 and "each model once" in twice.stderr


@pytest.fixture(scope="module")
def bundled_lila_inspected() -> dict:
    res = run("lila", "inspect", f"{BUNDLED}/lila", "--scene", "breakfast", "--layouts", "1", "--json", timeout=300)
    if res.returncode != 0:
        pytest.fail(res.stderr)  # a crash is a failure, never the expected shortfall
    return json.loads(res.stdout)


@pytest.mark.slow
def test_the_bundled_lila_undoes_a_motion_with_the_opposite_input(bundled_lila_inspected):
    """Issue 32's target for the bundled LILA: along the expert's path the opposite input undoes a motion (median
    reversibility ≤ −0.8 on every task). The model before (recipe ours) measured −0.17 (pick-banana), +0.04
    (basket), −0.28 (cereal), −0.32, −0.28 (pours)."""
    assert all(by["all"]["reversibility"] <= -0.8 for by in bundled_lila_inspected["expert"].values())


@pytest.mark.slow
@pytest.mark.xfail(strict=True, raises=AssertionError,
                   reason="issue 32's target: the bundled LILA's stick_coverage is 0.89 on pick-banana (1.00, 1.00, "
                   "0.98, 1.00 on the basket, cereal and pours)")
def test_the_bundled_lila_s_stick_stays_on_the_latents_it_was_trained_on(bundled_lila_inspected):
    """Issue 32's target: stick_coverage ≥ 0.9 on every task (the model before recorded none)."""
    coverage = bundled_lila_inspected["stick_coverage"]
    assert coverage is not None and all(c >= 0.9 for c in coverage.values()), coverage


def test_lila_inspect_refuses_what_it_cannot_measure(cli, tmp_path):
    policy = cli("lila", "inspect", f"{BUNDLED}/imitation", "--scene", "breakfast")
    assert policy.returncode == 2 and "policy" in policy.stderr and "Traceback" not in policy.stderr
    missing = cli("lila", "inspect", f"{BUNDLED}/lila", "--scene", "breakfast", "--study", str(tmp_path))
    assert missing.returncode == 2 and "Traceback" not in missing.stderr
    alone = cli("lila", "inspect", f"{BUNDLED}/lila", "--scene", "breakfast", "--method", "lila")
    assert alone.returncode == 2 and "--study" in alone.stderr
    not_demos = cli("lila", "inspect", f"{BUNDLED}/lila", "--scene", "breakfast", "--demos", str(tmp_path))
    assert not_demos.returncode == 2 and "not a dataset" in not_demos.stderr
