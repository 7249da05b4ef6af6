"""The PyBullet Panda, the breakfast scene, the endeff controller: safety under hostile input, grasps that need
contact, verified scripted demonstrations, and the benchmark's report."""
from __future__ import annotations

import json
from collections.abc import Iterator

import numpy as np
import pytest
from conftest import read_steps, write_trace
from lila_panda_bullet.expert import WANDER_S, PandaExpert
from test_replay import hostile_trace, window

from lila_core import Command
from lila_core.assemble import robot_and_scene
from lila_core.plugins import PluginManager

pytestmark = pytest.mark.slow
PANDA_LIMIT = 0.5 * np.array([2.175] * 4 + [2.61] * 3)


@pytest.fixture(scope="module")
def breakfast():
    robot, scene, hz = robot_and_scene(PluginManager().registry, "breakfast", None)
    yield robot, scene, hz
    robot.close()


def test_endeff_under_hostile_input_stays_within_half_the_datasheet(cli, tmp_path):
    trace = write_trace(tmp_path / "hostile.jsonl", hostile_trace())
    res = cli("lila-run", "--robot", "panda-bullet", "--input", "replay", "--set", f"input.path={trace}",
              "--controller", "endeff", "--duration", "6", "--fast", "--headless", "--json",
              "--log", str(tmp_path / "s"))
    assert res.returncode == 0, res.stderr
    json.loads(res.stdout)  # stdout holds only the summary, even with PyBullet's own printing
    steps = read_steps(tmp_path / "s")
    assert len(steps) == 120
    for s in steps:
        v = np.array(s["cmd_safe"], dtype=float)
        assert v.shape == (7,) and np.all(np.isfinite(v)) and np.all(np.abs(v) <= PANDA_LIMIT + 1e-9), s
        assert all(x is not None for x in s["q"])
    moving = [s for s in window(steps, 0.2, 0.5) if np.any(s["cmd_safe"])]
    assert moving  # the huge input did move the arm, within limits
    assert all(not np.any(s["cmd_safe"]) for s in window(steps, 1.5, 2.0))  # silence: stopped
    stop_steps = window(steps, 4.2, 4.55)
    assert stop_steps and all(not np.any(s["cmd_safe"]) and "stop" in s["safety"] for s in stop_steps)


def test_bench_loop_on_the_panda(cli):
    res = cli("lila", "bench", "loop", "--robot", "panda-bullet", "--controller", "endeff", "--steps", "400",
              "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["steps"] == 400 and out["realtime_factor"] > 0 and out["controller_p99_ms"] > 0


def test_a_grasp_needs_both_fingers_on_the_object(breakfast):
    robot, scene, hz = breakfast
    robot.reset(0)
    scene.reset(0)
    scene.arrange("pick-banana")
    for _ in range(10):  # close the gripper in the air, far from everything
        robot.apply(Command(joint_velocity=np.zeros(7), gripper=True))
        robot.step(1 / hz)
    assert scene.gripped is None and scene.held("pick-banana") is False
    score = scene.score(robot.state(), "pick-banana")
    assert score == {"reach": False, "grasp": False, "bring": False, "complete": False}
    frame = robot.render()
    assert frame.shape == (480, 640 + 480, 3) and frame.std() > 10  # the angled view and the view from above


def _at_the_banana(robot, scene, hz: float):  # type: ignore[no-untyped-def]
    """The scripted expert's hand at the banana's grasp point, the fingers open; returns the robot's state."""
    robot.reset(0)
    scene.reset(0)
    scene.arrange("pick-banana")
    expert = scene.expert(robot, "pick-banana", "il", np.random.default_rng(0))
    expert.goals = expert.goals[:2]  # above the banana, then down to its grasp point
    state = robot.state()
    while (command := expert.act(state)) is not None:
        robot.apply(command)
        robot.step(1 / hz)
        state = robot.state()
    return state


def _expert_path(robot, scene, hz: float, wander: float) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    """The tool's path of the expert's pure pick-banana at seed 0, up to its grasp, and where it closed the hand
    (the expert made by the scene, from its config)."""
    robot.reset(0)
    scene.reset(0)
    scene.config = scene.config.model_copy(update={"expert_wander": wander})
    scene.arrange("pick-banana")
    expert = scene.expert(robot, "pick-banana", "il", np.random.default_rng(0))
    expert.goals = expert.goals[:3]  # above the banana, down to its grasp point, close
    state, path = robot.state(), []
    while (command := expert.act(state)) is not None:
        robot.apply(command)
        robot.step(1 / hz)
        state = robot.state()
        path.append(state.ee_pose[:3])
    return np.array(path), np.asarray(state.ee_pose[:3])


def test_a_wandering_expert_strays_from_its_path_and_still_closes_where_it_would_have(breakfast):
    """``scene.expert_wander``: demonstrations that pass beside the path. The drift fades near the waypoint, so
    the hand closes where the plain expert's does (without the fade: 5 mm away, measured)."""
    robot, scene, hz = breakfast
    before = scene.config
    try:
        plain, grasped = _expert_path(robot, scene, hz, 0.0)
        strayed, at = _expert_path(robot, scene, hz, 0.05)
    finally:
        scene.config = before
    off = np.array([np.min(np.linalg.norm(plain - p, axis=1)) for p in strayed])
    assert np.percentile(off, 90) > 0.02  # away from the path by centimetres, not millimetres
    assert np.linalg.norm(at - grasped) < 0.003


def test_the_expert_s_drift_has_its_spread_and_time_and_fades_at_a_waypoint(breakfast):
    robot, scene, _ = breakfast
    expert = PandaExpert(robot, scene, "pick-banana", "il", np.random.default_rng(0), wander=0.05)
    drift = np.array([expert._drift(1.0) for _ in range(20000)])
    assert np.std(drift) == pytest.approx(0.05, rel=0.15)  # per axis, m/s
    lag = int(round(WANDER_S / expert.dt))  # correlated over WANDER_S: e^-1 at that lag
    assert np.corrcoef(drift[:-lag, 0], drift[lag:, 0])[0, 1] == pytest.approx(np.exp(-1.0), abs=0.1)
    raw = expert.drift.copy()
    assert np.allclose(expert._drift(0.0), 0.0) and not np.allclose(raw, 0.0)
    rng = np.random.default_rng(1)
    plain = PandaExpert(robot, scene, "pick-banana", "il", rng, wander=0.0)
    state = rng.bit_generator.state
    assert np.allclose(plain._drift(1.0), 0.0) and rng.bit_generator.state == state  # off: no draw at all


def test_a_grasp_holds_the_object_where_the_fingers_closed_on_it(breakfast):
    """A newcomer's closes on the banana lifted the hand 3 cm and the banana slipped out: the grasp's constraint
    took the hand's link frame for its centre of mass (4 cm apart), so it pulled the hand up off the table. The
    hand stays where it closed, the fingers stop on the banana, and the banana stays put in the hand."""
    robot, scene, hz = breakfast
    state = _at_the_banana(robot, scene, hz)
    before = np.array(state.ee_pose[:3])
    banana = np.array(scene.position("banana"))
    heights = []
    for _ in range(int(1.5 * hz)):
        robot.apply(Command(joint_velocity=np.zeros(7), gripper=True))
        robot.step(1 / hz)
        heights.append(robot.state().ee_pose[2])
    assert scene.holding("banana")
    assert max(heights) - before[2] < 0.003, max(heights) - before[2]  # 3.1 cm before
    assert robot.state().gripper > 0.02  # closed on the banana, not through it (0.000 before)
    assert np.linalg.norm(np.array(scene.position("banana")) - banana) < 0.005


def test_subgoals_are_published_for_every_task(breakfast):
    robot, scene, _ = breakfast
    robot.reset(1)
    scene.reset(1)
    for task in scene.tasks:
        scene.arrange(task)
        goals = scene.subgoals(task)
        kinds = [g.kind for g in goals]
        assert "grasp" in kinds and goals[0].kind == "move" and len(goals[0].position) == 3
        assert ("release" in kinds) != task.startswith("pour")


def test_the_papers_demonstration_backs_off_and_repeats_each_part():
    """Reach, back to home, reach again, grasp; lift, lower, lift; a pour's full tilt, back upright, tilted again."""
    from lila_panda_bullet.expert import repeating

    from lila_core import Subgoal

    up, tipped = (0.0, 0.0, 0.0, 1.0), (float(np.sin(1.1)), 0.0, 0.0, float(np.cos(1.1)))
    home = Subgoal("move", (0.3, 0.0, 0.5), up)
    pour = [Subgoal("move", (0.5, 0.0, 0.3), up), Subgoal("move", (0.5, 0.0, 0.2), up),
            Subgoal("grasp", (0.5, 0.0, 0.2)), Subgoal("move", (0.5, 0.0, 0.35), up),
            Subgoal("move", (0.5, 0.3, 0.3), up), Subgoal("move", (0.5, 0.3, 0.3), tipped),
            Subgoal("move", (0.5, 0.3, 0.3), up)]
    a, b, grasp, lift, pre, tilt, back = pour
    low = Subgoal("move", (0.5, 0.0, 0.2 + 0.01), up, 0.02)  # just above where it was grasped
    assert repeating(pour, home) == [a, home, a, b, grasp, lift, low, lift, pre, tilt, pre, tilt, back]
    pick = pour[:5] + [Subgoal("release", (0.5, 0.3, 0.3)), Subgoal("move", (0.5, 0.3, 0.42), up)]
    assert repeating(pick, home) == [a, home, a, b, grasp, lift, low, lift, *pick[4:]]  # no tilt: nothing more


@pytest.mark.parametrize("style", ["il", "lila", "paper"])
def test_verified_demonstrations(cli, tmp_path, style):
    tasks = "pick-banana,pick-fruit-basket,pick-cereal,pour-cereal,pour-coffee"
    res = cli("lila", "demos", "--scene", "breakfast", "--tasks", "all", "--style", style, "--per-task", "1",
              "--seed", "0", "--out", str(tmp_path / style), "--json", timeout=600)
    assert res.returncode == 0, res.stderr
    report = json.loads(res.stdout)["tasks"]
    assert all(report[t]["kept"] == 1 for t in tasks.split(",")), report
    index = json.loads((tmp_path / style / "index.json").read_text())
    assert {d["task"] for d in index["demos"]} == set(tasks.split(","))
    assert all(d["style"] == style and len(d["utterances"]) >= 15 for d in index["demos"])
    if style == "paper":  # the paper's: reach, pull back to the home pose, reach again, before the grasp
        from lila_panda_bullet.kinematics import HOME, PandaKinematics

        from lila_core.datasets import Dataset

        kin = PandaKinematics()
        home = kin.tool_T(HOME)[:3, 3]
        for demo in Dataset.load(tmp_path / style).demos:
            before = demo.q[: int(demo.gripper[0])]  # up to the grasp
            off = np.array([np.linalg.norm(kin.tool_T(q)[:3, 3] - home) for q in before])
            left = int(np.argmax(off > 0.1))
            assert off[0] < 0.01 and left > 0 and off[left:].min() < 0.03, demo.task  # started home, came back


def test_dispatch_jitter_delays_commands_and_reads():
    from lila_core.assemble import robot_and_scene as build

    registry = PluginManager().registry
    speeds = {}
    for jitter in (0.0, 0.04):
        robot, _, hz = build(registry, None, "panda-bullet", robot_config={"dispatch_jitter_s": jitter, "seed": 3})
        try:
            robot.reset(0)
            v = np.zeros(7)
            v[0] = 0.5
            robot.apply(Command(joint_velocity=v, gripper=False))
            robot.step(1 / hz)
            speeds[jitter] = robot.state().q[0]
        finally:
            robot.close()
    assert 0 < speeds[0.04] < speeds[0.0]  # late dispatch and an early read: less motion seen after one step


def test_a_zero_command_holds_the_pose_and_a_velocity_is_tracked(breakfast):
    """A newcomer's hand sank 1-2 mm/s with every command zero: the arm holds where it was left, through a close
    of the fingers, and still moves as fast as it is told."""
    robot, scene, hz = breakfast
    robot.reset()
    scene.reset(7)
    q0 = robot.state().q.copy()
    for k in range(int(22 * hz)):
        robot.apply(Command(joint_velocity=np.zeros(7), gripper=k >= 20 * hz))  # 20 s still, then a close
        robot.step(1 / hz)
    assert np.abs(robot.state().q - q0).max() < 1e-4
    v = np.array([0.3, 0.2, -0.2, 0.3, 0.1, 0.2, 0.4])
    q1 = robot.state().q.copy()
    for _ in range(int(hz)):
        robot.apply(Command(joint_velocity=v, gripper=True))
        robot.step(1 / hz)
    np.testing.assert_allclose(robot.state().q - q1, v, atol=0.01)
    np.testing.assert_allclose(robot.state().dq, v, atol=0.01)


@pytest.fixture
def own_breakfast() -> Iterator[tuple]:
    """A world of this test's own: it may take the table away, and no earlier test has moved it."""
    robot, scene, hz = robot_and_scene(PluginManager().registry, "breakfast", None)
    yield robot, scene, hz
    robot.close()


def _assert_the_table_is_under_the_hand(robot) -> None:  # type: ignore[no-untyped-def]
    """The premise of the tests that press on the table: it is in its place, its top under the hand."""
    from lila_panda_bullet.robot import TABLE_TOP

    low, high = robot.sim.getAABB(robot.table)
    hand = robot.state().ee_pose[:3]
    assert high[2] == pytest.approx(TABLE_TOP, abs=1e-6), (low, high)
    assert low[0] < hand[0] < high[0] and low[1] < hand[1] < high[1], (low, high, hand)


def _free(robot) -> None:  # type: ignore[no-untyped-def]
    robot.sim.resetBasePositionAndOrientation(robot.table, [0, 0, -5], [0, 0, 0, 1])


def test_an_arm_pressed_on_the_table_and_told_to_stop_winds_up_no_motion(own_breakfast):
    """Position control chases its reference: one left leading the joints of an arm pressed on the table would
    push on after a stop and spring on when freed (0.05 rad ahead, as this backend first had it). Pressed on the
    table, the reference leads by a control period's motion (5.6 mrad on joint 2); told to stop, it comes
    within HOLD of the joints, the arm stays where it stopped, and it stays there when the table is taken away
    from under it (without the stop's re-anchoring it sprang on 5.6 mrad)."""
    from lila_panda_bullet.robot import HOLD

    robot, scene, hz = own_breakfast
    state = _at_the_banana(robot, scene, hz)
    _assert_the_table_is_under_the_hand(robot)
    for _ in range(int(1.5 * hz)):  # on down at 5 cm/s: the fingertips meet the table
        v = np.linalg.pinv(robot.jacobian(state.q)) @ np.array([0, 0, -0.05, 0, 0, 0])
        robot.apply(Command(joint_velocity=v, gripper=False))
        robot.step(1 / hz)
        state = robot.state()
    assert state.ee_pose[2] < 0.01 and robot.sim.getContactPoints(robot.body, robot.table)
    lead = np.abs(robot.q_ref - state.q).max()
    assert lead > 2 * HOLD, lead  # the premise: the table blocks the arm, its reference wound up ahead of it
    stopped = state.q.copy()
    for _ in range(int(hz)):
        robot.apply(Command(joint_velocity=np.zeros(7), gripper=False))
        robot.step(1 / hz)
    assert np.abs(robot.q_ref - robot.state().q).max() <= HOLD
    assert np.abs(robot.state().q - stopped).max() < 0.005
    _free(robot)
    for _ in range(int(hz)):
        robot.apply(Command(joint_velocity=np.zeros(7), gripper=False))
        robot.step(1 / hz)
    assert np.abs(robot.state().q - stopped).max() < 0.005


def test_a_joint_held_still_and_pushed_by_the_table_does_not_spring_back_when_freed(own_breakfast):
    """Joint 4 alone drives the hand into the table, every other joint told to stand still: the table pushes
    joint 6 1.17 rad from where it was held. Held there at any cost, it stored 1.2 rad and snapped back at 5.5
    rad/s when the table went, a motion the safety filter never saw; its reference gives way past GIVE, so it
    comes back no further than that (5.5 mrad), slowly."""
    from lila_panda_bullet.robot import GIVE, HOLD

    robot, scene, hz = own_breakfast
    held = _at_the_banana(robot, scene, hz).q.copy()
    _assert_the_table_is_under_the_hand(robot)
    push = np.array([0, 0, 0, -0.3, 0, 0, 0])
    lowest = np.inf
    for v in [push] * int(2 * hz) + [np.zeros(7)] * int(0.5 * hz):
        robot.apply(Command(joint_velocity=v, gripper=False))
        robot.step(1 / hz)
        lowest = min(lowest, float(robot.state().ee_pose[2]))
    assert lowest < 0.01 and robot.sim.getContactPoints(robot.body, robot.table)  # the fingertips on the table
    pressed = robot.state().q.copy()
    # the premise: the table pushed joint 6 far from where it was held, and still presses it off its reference
    assert abs(pressed[5] - held[5]) > 0.5, pressed - held
    assert np.abs(robot.q_ref - pressed).max() > HOLD, robot.q_ref - pressed
    _free(robot)
    fastest = 0.0
    for _ in range(int(hz)):
        robot.apply(Command(joint_velocity=np.zeros(7), gripper=False))
        robot.step(1 / hz)
        fastest = max(fastest, float(np.abs(robot.state().dq).max()))
    assert np.abs(robot.state().q - pressed).max() <= GIVE and fastest < 0.2


def test_a_joint_held_still_is_not_moved_for_good_by_another_joint_s_motion(own_breakfast):
    """Joint 4 swung out at 1 rad/s and back, every other joint told to stand still: the swing jolts the others
    (1.4 mrad at most, held at their references). A reference that followed every joint standing still more than
    HOLD from it kept that jolt (13 mrad on joint 6); held at its reference, every joint ends where it started."""
    robot, scene, hz = own_breakfast
    robot.reset(0)
    scene.reset(0)
    still = Command(joint_velocity=np.zeros(7), gripper=False)
    for _ in range(int(hz)):
        robot.apply(still)
        robot.step(1 / hz)
    start = robot.state().q.copy()
    ramp = [5.0 * (k + 1) / hz for k in range(int(0.2 * hz))]  # 5 rad/s² up to 1 rad/s, held, and down
    swing = ramp + [1.0] * int(0.3 * hz) + [1.0 - r for r in ramp]
    jolt = 0.0
    for v4 in swing + [-v for v in swing]:
        robot.apply(Command(joint_velocity=np.array([0, 0, 0, v4, 0, 0, 0]), gripper=False))
        robot.step(1 / hz)
        jolt = max(jolt, float(np.abs(np.delete(robot.state().q - start, 3)).max()))
    assert jolt > 0.001, jolt  # the premise: the swing moved the joints held still further than the end allows
    for _ in range(int(hz)):
        robot.apply(still)
        robot.step(1 / hz)
    assert np.abs(robot.state().q - start).max() < 0.001


def test_a_reset_starts_an_episode_over_time_and_jitter_included():
    """The same seed gives the same episode: the robot's time restarts and its jitter draws repeat."""
    from lila_core.assemble import robot_and_scene as build

    robot, _, hz = build(PluginManager().registry, None, "panda-bullet", robot_config={"dispatch_jitter_s": 0.04})
    try:
        runs = []
        for _ in range(2):
            robot.reset(5)
            assert robot.state().t == 0.0
            v = np.full(7, 0.3)
            for _ in range(6):
                robot.apply(Command(joint_velocity=v, gripper=False))
                robot.step(1 / hz)
            runs.append(robot.state().q.copy())
        assert robot.t == pytest.approx(6 / hz)
        np.testing.assert_allclose(runs[0], runs[1], atol=1e-9)
    finally:
        robot.close()


def test_endeff_refuses_only_motion_further_into_a_singularity():
    from lila_placo_ee.controller import EndEffConfig, EndEffController, manipulability

    from lila_core import InputFrame, RobotState

    registry = PluginManager().registry
    robot, _, _ = robot_and_scene(registry, None, "panda-bullet")
    try:
        ctl = EndEffController(EndEffConfig())
        ctl.setup(robot)
        home = robot.reset(0)
        moving = ctl.act(home, InputFrame(axes=(1.0, 0.0)), None).joint_velocity
        assert np.linalg.norm(moving) > 0.05
        straight = np.array([0.0, 0.0, 0.0, -0.0698, 0.0, 0.0, 0.0])  # arm stretched up: near a singularity
        st = RobotState(q=straight, dq=np.zeros(7), ee_pose=robot.forward(straight), gripper=0.08, t=0.0)
        # sideways would take it further in: refused; forward bends it out of the singularity: allowed, so the
        # arm can always back out (a halt that refused everything once held it there)
        assert not np.any(ctl.act(st, InputFrame(axes=(0.0, 1.0)), None).joint_velocity)
        out = ctl.act(st, InputFrame(axes=(1.0, 0.0)), None).joint_velocity
        after = straight + out / robot.control_hz
        assert manipulability(robot.jacobian(after)) > manipulability(robot.jacobian(straight))
        ctl.act(home, InputFrame(axes=(0.0, 0.0), events=frozenset({"mode"})), None)
        assert ctl.mode == "z-roll"
    finally:
        robot.close()


def test_simulated_user_switches_modes_with_the_endeff_controller(cli, tmp_path):
    """A person on the mode-switching baseline presses `mode` when the current two axes cannot help; the
    simulated user, practised for a minute, does too, and reaches the banana."""
    res = cli("lila-run", "--robot", "panda-bullet", "--set", "robot.scene=breakfast", "--set",
              "session.task=pick-banana", "--input", "sim-user", "--set", "input.seed=0", "--controller", "endeff",
              "--set", "input.practice_s=60", "--duration", "30", "--fast", "--seed", "0", "--log", str(tmp_path / "s"),
              "--json")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    steps = read_steps(tmp_path / "s")
    assert sum("mode" in s["events"] for s in steps) >= 2
    assert len({s["mode"] for s in steps}) >= 2 and summary["subtasks"]["reach"]
    assert (tmp_path / "s" / "episode.gif").exists()


def test_control_rates_that_do_not_divide_the_physics_rate_are_refused(cli, tmp_path):
    res = cli("lila-run", "--robot", "panda-bullet", "--input", "keyboard", "--set", "robot.control_hz=100",
              "--steps", "2", "--log", str(tmp_path / "s"))
    assert res.returncode == 2 and "control_hz 100 does not divide physics_hz 240" in res.stderr
    assert "120" in res.stderr and "Traceback" not in res.stderr


def test_kinematics_from_the_urdf_without_its_meshes_match_the_full_urdf(tmp_path):
    import placo
    from lila_panda_bullet.kinematics import TOOL, PandaKinematics, urdf_path

    from lila_core import LilaError, kinematic_urdf

    stripped = kinematic_urdf(urdf_path())
    assert "<joint" in stripped and "<visual" not in stripped and "<collision" not in stripped
    full = placo.RobotWrapper(urdf_path(), placo.Flags.ignore_collisions)  # the meshes loaded: the slow way
    kin = PandaKinematics()
    for q in np.random.default_rng(0).uniform(-1.5, 1.5, (5, 7)):
        kin.set_q(q)
        for i, value in enumerate(q):
            full.set_joint(f"panda_joint{i + 1}", float(value))
        full.update_kinematics()
        assert np.allclose(kin.robot.get_T_world_frame(TOOL), full.get_T_world_frame(TOOL), atol=1e-12)
        expected = np.asarray(full.frame_jacobian(TOOL, "local_world_aligned"))[:, kin.v_index]
        assert np.allclose(kin.jacobian(q), expected)
    (tmp_path / "bad.urdf").write_text("<robot><link")
    with pytest.raises(LilaError, match="cannot read the robot's URDF"):
        kinematic_urdf(str(tmp_path / "bad.urdf"))


def test_the_quaternion_of_a_pose_is_the_pose_s_rotation():
    """quat_from_matrix in each of its branches (trace positive; each diagonal entry the largest), against the
    rotation the quaternion stands for."""
    from lila_panda_bullet.kinematics import quat_from_matrix
    from lila_simuser.geometry import matrix

    rng = np.random.default_rng(3)
    turns = [np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])]
    for _ in range(200):
        q = rng.normal(size=4)
        turns.append(matrix(q / np.linalg.norm(q)))
    for r in turns:
        q = quat_from_matrix(r)
        assert abs(np.linalg.norm(q) - 1.0) < 1e-12 and np.allclose(matrix(q), r, atol=1e-12)


def test_a_pour_about_the_lip_keeps_it_over_the_target_as_it_tips():
    """With ``pour_pivot: lip`` the pour's waypoints tip the cup about its lip: where the lip would be, held as
    grasped, is the same point above the target's centre at every waypoint of the turn, upright and tipped."""
    robot, scene, _ = robot_and_scene(PluginManager().registry, "breakfast", None, None,
                                   {"pour_pivot": "lip"})
    robot.reset(2)
    scene.reset(2)
    from lila_panda_bullet.scene import LIP, R_Y

    for task, target in (("pour-cereal", "bowl"), ("pour-coffee", "coffee")):
        scene.arrange(task)
        goals = scene.subgoals(task)
        lip_in_tool = R_Y.T @ (np.asarray(LIP) - (scene.grasp_point("cup") - scene.position("cup")))
        turn = [g for g in goals[4:] if g.kind == "move"]
        lips = [np.asarray(g.position) + _rotation(g.orientation) @ lip_in_tool for g in turn]
        above = scene.position(target) + [0, 0, scene.LIP_HEIGHT[task]]
        assert np.allclose(lips, above, atol=1e-6)
        tips = [2 * np.arccos(min(1.0, abs(float(np.dot(g.orientation, turn[0].orientation))))) for g in turn]
        assert max(tips) == pytest.approx(2.2, abs=1e-6) and tips[-1] == pytest.approx(0.0, abs=1e-6)
    robot.close()


def _rotation(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_endeff_plans_inside_the_limits_the_filter_keeps():
    """The QP plans with the robot's declared joint limits, kept a margin beyond the safety filter's (the URDF's
    are wider: joint 4's reaches 0 and −π where the Panda stops at −0.07 and −3.07): going straight down near the
    base, the elbow stays out of the band where the filter would stop it, and the other joints carry the tool."""
    from lila_placo_ee.controller import EndEffConfig, EndEffController

    from lila_core import InputFrame, RobotState

    registry = PluginManager().registry
    robot, _, _ = robot_and_scene(registry, None, "panda-bullet")
    try:
        ctl = EndEffController(EndEffConfig())
        ctl.setup(robot)
        lo = np.asarray(robot.limits().q_min) + EndEffConfig().limit_margin
        hi = np.asarray(robot.limits().q_max) - EndEffConfig().limit_margin
        q = np.array([0.19, -0.64, -0.70, -2.91, -0.54, 2.27, -0.71])  # over a bowl near the base, elbow folded
        ctl.act(RobotState(q=q, dq=np.zeros(7), ee_pose=robot.forward(q), gripper=0.08, t=0.0),
                InputFrame(axes=(0.0, 0.0), events=frozenset({"mode"})), None)  # to (z, roll)
        z0 = float(robot.forward(q)[2])
        for _ in range(30):  # 1.5 s of "down" at full deflection, followed kinematically
            st = RobotState(q=q, dq=np.zeros(7), ee_pose=robot.forward(q), gripper=0.08, t=0.0)
            q = q + ctl.act(st, InputFrame(axes=(-1.0, 0.0)), None).joint_velocity / robot.control_hz
            assert np.all(q >= lo - 1e-6) and np.all(q <= hi + 1e-6), np.round(q - lo, 3)
        assert float(robot.forward(q)[2]) < z0 - 0.05  # and the tool went down all the same
        # a posture beyond the QP's limits (the filter allows 0.1 rad) is planned from without an infeasible QP,
        # and the limits are the QP's own again for the next posture inside them
        beyond = q.copy()
        beyond[3] = robot.limits().q_min[3] + 0.02
        ctl.solver.solve(beyond, np.array([0.0, 0.0, -0.1, 0.0, 0.0, 0.0]))
        ctl.solver.solve(q, np.array([0.0, 0.0, -0.1, 0.0, 0.0, 0.0]))
        arm = ctl.solver.arm
        assert np.allclose([arm.wrapper.get_joint_limits(n)[0] for n in arm.joints], lo)
        assert np.allclose([arm.wrapper.get_joint_limits(n)[1] for n in arm.joints], hi)
    finally:
        robot.close()


def test_endeff_reaches_the_cereal_bowl_near_the_base():
    """The expert's grasps of the cereal bowl close to the base lie at manipulability 0.005-0.011 (the elbow folded):
    end-effector control must reach them from home, straight at the waypoint above and then down (an earlier halt
    below 0.01 stopped it some 6 cm short, and every tool-space decoder with it)."""
    from lila_placo_ee.controller import EndEffConfig, TwistSolver
    from scipy.spatial.transform import Rotation

    from lila_core.safety import SafetyConfig

    robot, _, _ = robot_and_scene(PluginManager().registry, None, "panda-bullet")
    try:
        solver = TwistSolver(robot, "endeff", EndEffConfig())
        limits = robot.limits()
        margin = SafetyConfig().joint_limit_margin  # where the filter stops a joint moving toward its limit
        lo, hi = np.asarray(limits.q_min) + margin, np.asarray(limits.q_max) - margin
        down = Rotation.from_quat([0.7071, 0.7071, 0.0, 0.0])  # the grasp's orientation (x, y, z, w)
        for grasp in ([0.274, -0.132, 0.039], [0.268, -0.097, 0.042], [0.300, -0.170, 0.044]):
            q = robot.reset(0).q
            for waypoint in ([grasp[0], grasp[1], grasp[2] + 0.12], grasp):
                for _ in range(200):
                    pose = robot.forward(q)
                    off = np.asarray(waypoint) - pose[:3]
                    turn = (down * Rotation.from_quat(pose[3:]).inv()).as_rotvec()
                    d, a = np.linalg.norm(off), np.linalg.norm(turn)
                    twist = np.concatenate([off / max(d, 1e-9) * min(0.1, 20 * d),
                                            turn / max(a, 1e-9) * min(0.5, 20 * a)])
                    q = np.clip(q + solver.solve(q, twist) / robot.control_hz, lo, hi)
            assert np.linalg.norm(robot.forward(q)[:3] - grasp) < 0.01, (grasp, np.round(q, 2))
    finally:
        robot.close()
