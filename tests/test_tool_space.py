"""Tool-space decoders (lila-tool, nolang-tool): trained on the tool's motion along demonstrations, driven through
end-effector control's QP. The real Panda's kinematics (PyBullet) and the real placo QP throughout."""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace

import numpy as np
import pytest
import torch
from lila_models import folder
from lila_models.samples import build_samples
from lila_models.train import Recipe, Trainer
from test_models import bank_for

from lila_core import ConfigError, InputFrame, LilaError
from lila_core.assemble import robot_and_scene
from lila_core.datasets import Dataset, Demo
from lila_core.plugins import PluginManager


@pytest.fixture(scope="module")
def panda() -> Iterator:
    robot, _, _ = robot_and_scene(PluginManager().registry, None, "panda-bullet")
    yield robot
    robot.close()


def kinematics(robot):  # type: ignore[no-untyped-def]
    return lambda q: (np.asarray(robot.forward(q)), np.asarray(robot.jacobian(q)))


def panda_demos(robot, n=6, t=40) -> Dataset:  # type: ignore[no-untyped-def]
    """Two tasks from the Panda's home: one sweeps the shoulder and wrist, the other folds the elbow."""
    home = robot.reset(0).q
    rng = np.random.default_rng(0)
    ways = {"sweep": np.array([0.4, 0.2, 0.0, -0.2, 0.0, 0.2, 0.3]), "fold": np.array([0, -0.3, 0, 0.4, 0, 0.3, 0])}
    x = np.linspace(0, 1, t)[:, None]
    demos = [Demo(task, home + (x * x * (3 - 2 * x)) * ways[task] + rng.normal(0, 0.002, (t, 7)),
                  ["sweep it"] if task == "sweep" else ["fold it"])
             for task in ("sweep", "fold") for _ in range(n // 2)]
    return Dataset(demos, 10.0)


def _rotvec(r: np.ndarray) -> np.ndarray:
    angle = np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1))
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    return axis * (0.5 if angle < 1e-8 else angle / (2 * np.sin(angle)))


def _matrix(quat: np.ndarray) -> np.ndarray:
    x, y, z, w = quat
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_the_targets_are_the_tools_motion_from_the_noisy_state(panda):
    """The recomputed action in the tool's space: from the tool where the noisy state puts it to where the clean
    state w steps on does, position and rotation (world frame), to first order in the noise."""
    ds = panda_demos(panda)
    s = build_samples(ds.demos, bank_for(ds), windows=4, rounds=1, noise_std=0.01, seed=0, kinematics=kinematics(panda))
    idx = torch.arange(0, len(s), max(1, len(s) // 60))
    noisy = s.states(idx)
    got = s.actions(idx, noisy).numpy()
    exact, naive = [], []
    for i, row in enumerate(idx.tolist()):
        here, there = panda.forward(noisy[i].double().numpy()), panda.forward(s.clean[s.dst[row]].double().numpy())
        clean = panda.forward(s.clean[s.src[row]].double().numpy())
        exact.append(np.r_[there[:3] - here[:3], _rotvec(_matrix(there[3:]) @ _matrix(here[3:]).T)])
        naive.append(np.r_[there[:3] - clean[:3], _rotvec(_matrix(there[3:]) @ _matrix(clean[3:]).T)])
    exact, naive = np.asarray(exact), np.asarray(naive)
    error = np.abs(got - exact).max()
    # the first-order correction leaves the noise's square and its product with the window's rotation (measured:
    # 1.8e-3 at most), where leaving the noise's motion out errs by 0.04
    assert error < 3e-3
    assert np.abs(naive - exact).max() > 10 * error


def train_tool(robot, arch="lila-tool", epochs=3):  # type: ignore[no-untyped-def]
    ds = panda_demos(robot)
    bank = bank_for(ds)
    recipe = Recipe(arch=arch, latent_dim=2, epochs=epochs, seed=0, group_size=64, groups_per_batch=4, windows=4)
    return Trainer(ds, bank, recipe, kinematics=kinematics(robot)).run(progress=False), bank, ds


def test_a_tool_space_decoder_needs_the_arms_kinematics(panda):
    ds = panda_demos(panda)
    with pytest.raises(LilaError, match="kinematics"):
        Trainer(ds, bank_for(ds), Recipe(arch="lila-tool", latent_dim=2))
    with pytest.raises(LilaError, match="takes no"):
        Trainer(ds, bank_for(ds), Recipe(arch="lila-odd", latent_dim=2), kinematics=kinematics(panda))


@pytest.fixture(scope="module")
def tool_model(panda, tmp_path_factory):  # type: ignore[no-untyped-def]
    trained, bank, ds = train_tool(panda)
    return folder.save(trained, bank, ds.data_hz, tmp_path_factory.mktemp("m") / "lila-tool", ds.tasks), bank, ds


def test_a_tool_space_model_decodes_opposite_twists_for_opposite_inputs(tool_model):
    from lila_models.runtime import TrainedModel

    path, bank, ds = tool_model
    model = TrainedModel.from_folder(path, "lila-tool")
    assert model.action == "tool_twist" and model.conditioned
    q = np.stack([ds.demos[0].q[5], ds.demos[1].q[20]])
    z = np.array([[0.6, -0.3], [0.2, 0.9]])
    twist = model.decode_twist(q, z, bank.embeddings[0])
    assert twist.shape == (2, 6) and np.all(np.isfinite(twist)) and np.abs(twist).max() > 1e-4
    assert np.allclose(model.decode_twist(q, -z, bank.embeddings[0]), -twist, atol=1e-6)
    with pytest.raises(LilaError, match="decode_twist"):  # the contract's decode is joint velocities: refused
        model.decode(q, z, bank.embeddings[0])


def test_the_twist_is_the_networks_output_in_metres_and_radians_per_second(tool_model):
    """Each axis back in its own units (tool_std), over the windows' mean span at the data rate, times pace."""
    from lila_models.runtime import TrainedModel

    from lila_core.modelfolder import read_meta, write_meta

    path, bank, ds = tool_model
    model = TrainedModel.from_folder(path, "lila-tool")
    q, z = ds.demos[0].q[5:7], np.array([[0.6, -0.3], [-0.5, 0.4]])
    with torch.no_grad():
        e = torch.from_numpy(bank.embeddings[:1].astype(np.float32))
        raw = model.loaded.net.decode(torch.from_numpy(model.fields.normalise(q)).unsqueeze(0),
                                      torch.from_numpy(model._latents(z, bank.embeddings[:1])).unsqueeze(0),
                                      model.loaded.net.films(e)[1])[0].numpy()
    meta = read_meta(path)
    std, per_s = np.asarray(meta["tool_std"]), meta["data_hz"] * 2 / (1 + meta["windows"])
    twist = model.decode_twist(q, z, bank.embeddings[0])
    assert np.allclose(twist, raw * std * per_s, rtol=1e-5, atol=1e-9)
    write_meta(path, {**meta, "pace": {"gain": 2.5}})
    try:
        paced = TrainedModel.from_folder(path, "lila-tool").decode_twist(q, z, bank.embeddings[0])
    finally:
        write_meta(path, meta)
    assert np.allclose(paced, 2.5 * twist, rtol=1e-5)


def _grounded(bank, utterance):  # type: ignore[no-untyped-def]
    from lila_core import Grounded

    i = bank.utterances.index(utterance)
    return Grounded(utterance, utterance, bank.embeddings[i], bank.tasks[i], 1.0, True)


def test_lila_tool_turns_the_decoded_twist_into_joint_velocities_with_the_qp(panda, tool_model):
    from lila_latent.controller import LearnedConfig, LilaController
    from lila_placo_ee.latent import LatentToolConfig, LilaToolController, NoLangToolController

    path, bank, _ = tool_model
    ctl = LilaToolController(LatentToolConfig(model=path))
    ctl.setup(panda)
    state = panda.reset(0)
    grounded = _grounded(bank, "sweep it")
    assert not np.any(ctl.act(state, InputFrame(axes=(0.8, 0.0)), None).joint_velocity)  # no instruction: still
    twist = ctl.model.decode_twist(state.q[None], np.array([[0.8, 0.0]]), grounded.embedding)[0]
    command = ctl.act(state, InputFrame(axes=(0.8, 0.0)), grounded)
    moved = panda.jacobian(state.q) @ command.joint_velocity
    cos = float(moved[:3] @ twist[:3] / (np.linalg.norm(moved[:3]) * np.linalg.norm(twist[:3])))
    assert cos > 0.98 and 0.8 < np.linalg.norm(moved[:3]) / np.linalg.norm(twist[:3]) < 1.2
    assert np.allclose(command.ee_twist, twist)
    batch = ctl.preview_many(state, [InputFrame(axes=(0.8, 0.0)), InputFrame(axes=(0.0, 0.0))], grounded)
    assert np.allclose(batch[0].joint_velocity, command.joint_velocity, atol=1e-9)
    assert not np.any(batch[1].joint_velocity)
    fast = LilaToolController(LatentToolConfig(model=path, speed=1.5))
    fast.setup(panda)
    assert np.allclose(fast.act(state, InputFrame(axes=(0.8, 0.0)), grounded).ee_twist, 1.5 * twist)
    with pytest.raises(ConfigError, match="a tool-space decoder .*; drive it with --controller lila-tool$"):
        LilaController(LearnedConfig(model=path))
    with pytest.raises(ConfigError, match="none is bundled"):
        LilaToolController(LatentToolConfig())
    with pytest.raises(ConfigError, match="drive it with --controller lila-tool"):
        NoLangToolController(LatentToolConfig(model=path))


def test_lila_tool_tells_a_decoder_that_reads_the_hand_whether_it_is_closed(panda, tmp_path):
    """A tool-space decoder trained with --hand is told the hand's state from the gripper's opening, as the joint
    decoders' controllers tell theirs (test_models.py): the command differs with the hand open and closed."""
    from lila_placo_ee.latent import LatentToolConfig, LilaToolController

    ds = panda_demos(panda)
    for demo in ds.demos[1::2]:
        demo.gripper = np.array([0], dtype=np.int64)  # held from the first step
    bank = bank_for(ds)
    recipe = Recipe(arch="lila-tool", latent_dim=2, epochs=3, seed=0, group_size=64, groups_per_batch=4, windows=4,
                    hand=True)
    trained = Trainer(ds, bank, recipe, kinematics=kinematics(panda)).run(progress=False)
    ctl = LilaToolController(LatentToolConfig(model=folder.save(trained, bank, ds.data_hz, tmp_path / "m", ds.tasks)))
    ctl.setup(panda)
    assert ctl.model.reads_hand
    state, grounded, frame = panda.reset(0), _grounded(bank, "sweep it"), InputFrame(axes=(0.8, 0.0))
    twists = {}
    for closed, width in ((0.0, 0.08), (1.0, 0.01)):
        twists[closed] = ctl.model.decode_twist(state.q[None], np.array([[0.8, 0.0]]), grounded.embedding,
                                                np.array([closed]))[0]
        command = ctl.act(replace(state, gripper=width), frame, grounded)
        assert np.allclose(command.ee_twist, twists[closed])
    assert not np.allclose(twists[0.0], twists[1.0])


def test_the_tool_controllers_refuse_a_joint_space_model_and_a_halt_above_the_slow_down(tmp_path):
    from lila_placo_ee.latent import LatentToolConfig, LilaToolController
    from pydantic import ValidationError
    from test_models import train_small

    trained, bank, ds = train_small(arch="lila-odd", latent=2)
    path = folder.save(trained, bank, ds.data_hz, tmp_path / "lila-odd", ds.tasks)
    with pytest.raises(ConfigError, match="decodes joint velocities, not the tool's motion.*--controller lila$"):
        LilaToolController(LatentToolConfig(model=path))
    with pytest.raises(ValidationError, match="slows before it halts"):
        LatentToolConfig(model=path, slow_manipulability=0.01, halt_manipulability=0.02)
    from lila_placo_ee.controller import EndEffConfig

    with pytest.raises(ValidationError, match="slows before it halts"):  # end-effector control's own, equal
        EndEffConfig(slow_manipulability=0.02, halt_manipulability=0.02)


def test_nolang_tool_moves_without_an_instruction_and_refuses_an_arm_of_other_limits(panda, tmp_path):
    from lila_placo_ee.latent import LatentToolConfig, NoLangToolController

    trained, bank, ds = train_tool(panda, arch="nolang-tool", epochs=2)
    path = folder.save(trained, bank, ds.data_hz, tmp_path / "nolang-tool", ds.tasks)
    ctl = NoLangToolController(LatentToolConfig(model=path))
    ctl.setup(panda)
    state = panda.reset(0)
    command = ctl.act(state, InputFrame(axes=(0.7, -0.4)), None)
    assert np.linalg.norm(command.joint_velocity) > 1e-3 and np.linalg.norm(command.ee_twist) > 1e-4
    limits = panda.limits()
    other = folder.save(trained, bank, ds.data_hz, tmp_path / "other-arm", ds.tasks,
                        (list(limits.q_min - 0.1), list(limits.q_max)))
    with pytest.raises(ConfigError, match="joint limits differ"):
        NoLangToolController(LatentToolConfig(model=other)).setup(panda)


def test_the_speed_multiplies_a_joint_space_models_velocities(tmp_path):
    from lila_latent.controller import LearnedConfig, NoLangController
    from test_models import train_small

    trained, bank, ds = train_small(arch="nolang-odd", latent=2)
    path = folder.save(trained, bank, ds.data_hz, tmp_path / "nolang-odd", ds.tasks)
    q = ds.demos[0].q[5]
    from lila_core import RobotState

    state = RobotState(q=q, dq=np.zeros(3), ee_pose=np.zeros(7), gripper=0.0, t=0.0)
    frame = InputFrame(axes=(0.6, -0.2))
    slow = NoLangController(LearnedConfig(model=path)).act(state, frame, None).joint_velocity
    fast = NoLangController(LearnedConfig(model=path, speed=2.0)).act(state, frame, None).joint_velocity
    assert np.abs(slow).max() > 0 and np.allclose(fast, 2.0 * slow)


def test_lila_train_asks_for_the_robot_of_a_tool_space_decoder(cli, tmp_path):
    res = cli("lila", "train", "--data", str(tmp_path), "--arch", "lila-tool", "--out", str(tmp_path / "m"))
    assert res.returncode == 2 and "--robot: required" in res.stderr
    res = cli("lila", "train", "--data", str(tmp_path), "--arch", "lila-odd", "--robot", "panda-bullet",
              "--out", str(tmp_path / "m"))
    assert res.returncode == 2 and "--robot: only for" in res.stderr
    res = cli("lila", "train", "--data", str(tmp_path), "--threads", "0", "--out", str(tmp_path / "m"))
    assert res.returncode == 2 and "--threads" in res.stderr
    from test_models import synthetic

    synthetic().save(tmp_path / "three-joints")
    res = cli("lila", "train", "--data", str(tmp_path / "three-joints"), "--arch", "lila-tool", "--robot",
              "panda-bullet", "--out", str(tmp_path / "m"))
    assert res.returncode == 2 and "--robot panda-bullet: it has 7 joints, the demonstrations 3" in res.stderr
