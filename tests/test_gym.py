"""The breakfast scene as a gymnasium environment (plugins/lila_gym, docs/ecosystem.md): gymnasium's own checker,
a random agent, the scripted expert through raw joint velocities, and seeded layouts."""
from __future__ import annotations

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium", reason="gymnasium is not installed (pip install -e '.[gym]')")
import lila_gym  # noqa: E402,F401  (registers the environments)

pytestmark = pytest.mark.slow


def test_gymnasium_s_checker_passes_and_a_random_agent_runs():
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make("lila/PandaBreakfast-v0", task="pick-banana", control="lila", max_seconds=5.0)
    try:
        check_env(env.unwrapped, skip_render_check=True)
        obs, info = env.reset(seed=1)
        assert info["understood"] and info["task"] == "pick-banana"  # the task's words, grounded
        assert env.action_space.shape == (3,)  # the stick's two axes, then the gripper
        moved, total, steps = 0.0, 0.0, 0
        first = obs["tool"][:3].copy()
        while True:
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            assert env.observation_space.contains(obs) and reward >= 0
            moved = max(moved, float(np.linalg.norm(obs["tool"][:3] - first)))
            total, steps = total + reward, steps + 1
            if terminated or truncated:
                break
        assert truncated and steps == 100  # 5 s at 20 Hz
        assert moved > 0.02  # the decoder moved the arm, through the filter
    finally:
        env.close()


def test_a_seeded_episode_steps_the_same_whatever_ran_before_it():
    """The same seed and action give the same step after any history: PyBullet's contact pairs are kept in a
    deterministic order (without it, seeds 2, 6 and 7 here stepped the objects up to 4 cm apart)."""
    env = gymnasium.make("lila/PandaBreakfast-v0", task="pick-banana", control="lila", max_seconds=5.0).unwrapped
    try:
        for seed in range(8):
            env.action_space.seed(seed)
            action = env.action_space.sample()
            env.reset(seed=seed)
            first = env.step(action)[0]
            env.reset(seed=seed)
            again = env.step(action)[0]
            assert all(np.array_equal(first[k], again[k]) for k in first), seed
    finally:
        env.close()


def test_the_scripted_expert_completes_pick_banana_through_raw_joint_velocities():
    env = gymnasium.make("lila/PandaBreakfast-v0", task="pick-banana", control="joints", max_seconds=40.0)
    try:
        base = env.unwrapped
        obs, _ = env.reset(seed=4)
        expert = base.scene.expert(base.robot, "pick-banana", "il", np.random.default_rng(0))
        dq_max = np.asarray(base.robot.limits().dq_max)
        closed, total = False, 0.0
        for _ in range(base.max_steps):
            command = expert.act(base.state)
            v = np.zeros(7) if command is None else np.asarray(command.joint_velocity)
            if command is not None and command.gripper is not None:
                closed = bool(command.gripper)
            action = np.append(np.clip(v / dq_max, -1, 1), 1.0 if closed else -1.0).astype(np.float32)
            obs, reward, terminated, truncated, info = env.step(action)
            total += reward
            if terminated or truncated:
                break
        assert terminated and info["subtasks"]["complete"]
        assert total == 4.0  # reach, grasp, bring, complete: one each
    finally:
        env.close()


def test_a_seed_lays_the_same_table_out_again_and_modes_have_their_action():
    env = gymnasium.make("lila/PandaBreakfast-v0", control="endeff", max_seconds=2.0)
    try:
        assert env.action_space.shape == (4,)  # two axes, gripper, mode
        a, _ = env.reset(seed=11)
        b, _ = env.reset(seed=11)
        c, _ = env.reset(seed=12)
        assert np.array_equal(a["objects"], b["objects"]) and not np.allclose(a["objects"], c["objects"])
        _, _, _, _, info = env.step(np.array([0, 0, -1, 1], dtype=np.float32))
        assert env.unwrapped.loop.controller.mode == "z-roll"  # the mode element's rise: the next mode
    finally:
        env.close()


def test_the_environment_s_speed_is_benchmarked_against_the_bare_loop(cli):
    import json

    res = cli("lila", "bench", "gym", "--control", "joints", "--steps", "60", "--json")
    assert res.returncode == 0, res.stderr
    result = json.loads(res.stdout)
    assert result["steps"] == 60 and result["loop_hz"] > 0
    assert 0.3 < result["ratio"] < 3  # loosely: a short run on a busy machine (docs/benchmarks.md has the numbers)


def test_the_docs_gymnasium_loop_runs_as_written(tmp_path):
    """docs/ecosystem.md's first Python block, run as a user would paste it."""
    import re
    import subprocess
    import sys

    from conftest import ROOT

    text = (ROOT / "docs" / "ecosystem.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    assert "gymnasium.make(\"lila/PandaBreakfast-v0\"" in code
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]


def test_the_gym_input_is_refused_in_a_lila_run_session(cli, tmp_path):
    res = cli("lila-run", "--robot", "cross2d", "--controller", "direct", "--input", "gym", "--fast",
              "--duration", "1", "--log", str(tmp_path / "s"))
    assert res.returncode != 0 and "a lila-run session has none: choose another --input" in res.stderr
    assert "Traceback" not in res.stderr and not (tmp_path / "s").exists()
