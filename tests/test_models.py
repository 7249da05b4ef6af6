"""Models: training is deterministic and vectorised, folders are safetensors + JSON and fail clearly."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest
import torch
from lila_models import folder
from lila_models.runtime import TrainedModel
from lila_models.samples import build_samples
from lila_models.train import Recipe, Trainer

from lila_core import LilaError
from lila_core.bank import ExemplarBank
from lila_core.datasets import Dataset, Demo


def synthetic(n_demos=6, t=40, seed=0, smooth=False) -> Dataset:
    """Two tasks on a 3-joint arm: joint 0 rises, or joint 1 falls, with a little wobble; at a constant speed, or
    (``smooth``) starting and stopping from rest as a person's or the expert's motions do."""
    rng = np.random.default_rng(seed)
    demos = []
    for k in range(n_demos):
        task = "raise" if k % 2 == 0 else "lower"
        q = np.zeros((t, 3))
        axis, sign = (0, 1.0) if task == "raise" else (1, -1.0)
        x = np.linspace(0, 1, t)
        q[:, axis] = sign * (x * x * (3 - 2 * x) if smooth else x)
        q += rng.normal(0, 0.002, q.shape)
        demos.append(Demo(task, q, ["lift it", "raise the arm"] if task == "raise" else ["drop it", "lower it"]))
    return Dataset(demos, 20.0)


def bank_for(ds: Dataset) -> ExemplarBank:
    pairs = sorted({(u, d.task) for d in ds.demos for u in d.utterances})
    rng = np.random.default_rng(1)
    return ExemplarBank([u for u, _ in pairs], [t for _, t in pairs], rng.normal(size=(len(pairs), 16)), "test")


def test_samples_recompute_actions_from_noisy_states():
    ds = synthetic()
    s = build_samples(ds.demos, bank_for(ds), windows=3, rounds=2, noise_std=0.01, seed=0)
    expected = sum(2 * len(d.utterances) * sum(len(d.q) - w for w in (1, 2, 3)) for d in ds.demos)
    assert len(s) == expected
    idx = torch.arange(0, len(s), 7)
    noisy = s.states(idx)
    assert torch.allclose(s.actions(idx, noisy) + noisy, s.clean[s.dst[idx]])
    assert 0.005 < float((noisy - s.clean[s.src[idx]]).std()) < 0.015  # σ = 0.01 noise


def test_reversed_windows_add_the_way_back_along_every_demonstration():
    """--reverse: every (state, window) pair also run backwards, from q[i + w] to q[i]; without noise the two
    sets of actions are each other's negatives, pair for pair."""
    ds = synthetic()
    bank = bank_for(ds)
    forward = build_samples(ds.demos, bank, windows=3, rounds=1, noise_std=0.0, seed=0)
    both = build_samples(ds.demos, bank, windows=3, rounds=1, noise_std=0.0, seed=0, reverse=True)
    assert len(both) == 2 * len(forward)
    pairs = lambda s: set(zip(s.src.tolist(), s.dst.tolist(), s.utt.tolist()))  # noqa: E731
    assert pairs(both) == pairs(forward) | {(b, a, u) for a, b, u in pairs(forward)}
    idx = torch.arange(len(both))
    actions = both.actions(idx, both.states(idx))
    by_pair = {k: actions[i] for i, k in enumerate(zip(both.src.tolist(), both.dst.tolist()))}
    assert all(torch.allclose(by_pair[(a, b)], -by_pair[(b, a)]) for a, b in list(by_pair)[:200])


def train_small(arch="lila", seed=3, epochs=2, latent=1):
    ds = synthetic()
    bank = bank_for(ds)
    recipe = Recipe(arch=arch, latent_dim=latent, epochs=epochs, seed=seed, group_size=64, groups_per_batch=4,
                    windows=4)
    return Trainer(ds, bank, recipe).run(progress=False), bank, ds


def test_training_is_deterministic_for_a_seed():
    a, _, _ = train_small(seed=5)
    b, _, _ = train_small(seed=5)
    c, _, _ = train_small(seed=6)
    for (k, va), vb in zip(a.net.state_dict().items(), b.net.state_dict().values()):
        assert torch.equal(va, vb), k
    assert any(not torch.equal(va, vc) for va, vc in zip(a.net.state_dict().values(), c.net.state_dict().values()))
    assert a.metrics["val_loss"] is not None and a.metrics["samples_per_s"] > 0


@pytest.mark.parametrize("arch", ["lila", "nolang", "imitation", "lila-odd", "nolang-odd"])
def test_folder_roundtrip(tmp_path, arch):
    trained, bank, ds = train_small(arch=arch)
    out = folder.save(trained, bank, ds.data_hz, tmp_path / arch, ds.tasks)
    assert sorted(p.name for p in out.iterdir()) == ["model.json", "model.safetensors"]
    model = TrainedModel.from_folder(out, arch)
    q = ds.demos[0].q[5]
    emb = bank.embeddings[0]
    direct = trained.net
    direct.eval()
    z = np.zeros((1, model.latent_dim)) + 0.7
    v = model.decode(q[None], z, emb if model.conditioned else None)[0]
    assert v.shape == (3,) and np.all(np.isfinite(v))
    batch = model.decode(np.stack([q, q]), np.zeros((2, model.latent_dim)) + 0.5, emb if model.conditioned else None)
    assert np.allclose(batch[0], batch[1], rtol=1e-5, atol=1e-6)  # float32: a batch may round rows apart


def test_a_folder_records_where_each_tasks_training_latents_fall_on_the_stick(tmp_path):
    """latent_support: the cells (of a grid over the box holding nearly all of them) with each task's latents;
    stick_coverage: the share of the stick's square that decodes latents in them. The 95th-percentile scale puts
    the stick on latents the model never saw, so a 2-D latent learned from one-dimensional motions fills a band,
    never the whole square."""
    from lila_models.train import SUPPORT_GRID
    from lila_study.geometry import stick_coverage

    from lila_core.modelfolder import read_meta

    trained, bank, ds = train_small(arch="nolang", latent=2, epochs=3)
    meta = read_meta(folder.save(trained, bank, ds.data_hz, tmp_path / "m", ds.tasks))
    support = meta["latent_support"]
    assert support["grid"] == SUPPORT_GRID and set(support["cells"]) == {"raise", "lower"}
    assert all(0 <= c < SUPPORT_GRID ** 2 for cells in support["cells"].values() for c in cells)
    coverage = stick_coverage(meta)
    assert coverage == meta["stick_coverage"] and set(coverage) == {"raise", "lower"}
    assert all(0 < c < 0.9 for c in coverage.values())
    older = {"latent_dim": 2, "latent_support": {"grid": 10, "cells": {"raise": [1, 2, 3]}}}  # before stick_coverage
    assert stick_coverage(older) == {"raise": 0.03}
    policy, pbank, _ = train_small(arch="imitation")
    assert "latent_support" not in read_meta(folder.save(policy, pbank, ds.data_hz, tmp_path / "p", ds.tasks))
    assert stick_coverage({"latent_dim": 2}) is None  # a model trained before latent_support: not recorded


def band(n=4000, seed=0, one_sided=True) -> np.ndarray:
    """Latents of a thin, tilted band, on one side of the origin or both."""
    rng = np.random.default_rng(seed)
    t = rng.uniform(0.0 if one_sided else -1.0, 1.0, n) * 3.0
    z = np.stack([t, 0.1 * rng.normal(size=n)], axis=1)
    c, s = np.cos(0.6), np.sin(0.6)
    return z @ np.array([[c, s], [-s, c]])


def test_the_range_map_keeps_the_stick_on_the_latents_training_produced():
    """The stick's centre is z = 0; its whole disk lands within each task's latents, which the paper's scale
    does not do for a thin tilted band; where training put no latents the stick does not reach (no
    extrapolation), unless the decoder is odd and has seen −z wherever it saw z."""
    from lila_models.stick import StickMap, fit

    z = band()
    tasks = np.array(["reach"] * len(z))
    plain, odd = StickMap(fit(z, tasks, odd=False)), StickMap(fit(z, tasks, odd=True))
    assert np.allclose(plain.latents(np.zeros((1, 2)), ["reach"]), 0.0)
    angles = np.linspace(-np.pi, np.pi, 64, endpoint=False)
    rim = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    reached = plain.latents(rim, ["reach"] * len(rim))
    along = reached @ np.array([np.cos(0.6), np.sin(0.6)])
    assert along.min() > -0.3 and along.max() > 1.2  # into the band (0 … 3) to its typical latent, never the empty side
    assert np.abs(reached @ np.array([-np.sin(0.6), np.cos(0.6)])).max() < 0.3  # never off the band's width
    mirrored = odd.latents(rim, ["reach"] * len(rim)) @ np.array([np.cos(0.6), np.sin(0.6)])
    assert mirrored.min() < -1.2 and mirrored.max() > 1.2
    scale = np.quantile(np.abs(z), 0.95, axis=0)
    square = rim * scale  # the paper's map: the stick's rim on the axes' 95th percentiles
    off_band = np.abs(square @ np.array([-np.sin(0.6), np.cos(0.6)])) > 0.3
    assert off_band.mean() > 0.5


def test_a_range_stick_covers_more_of_the_stick_than_the_scale_on_the_same_network(tmp_path):
    """--stick range changes only the stick's map (the network is the same seed's, bit for bit); its coverage is
    higher, and it is what the folder decodes with. (This tiny network's latents sit in a blob off the origin, so
    the stick's inner part crosses latents it never saw either way: the band test above is the map's geometry.)"""
    from lila_core.modelfolder import read_meta

    ds, runs = synthetic(), {}
    for stick in ("scale", "range"):
        recipe = Recipe(arch="lila", latent_dim=2, epochs=3, seed=4, group_size=64, groups_per_batch=4, windows=4,
                        stick=stick)
        trained = Trainer(ds, bank_for(ds), recipe).run(progress=False)
        runs[stick] = read_meta(folder.save(trained, bank_for(ds), ds.data_hz, tmp_path / stick, ds.tasks))
    assert "stick_map" in runs["range"] and "stick_map" not in runs["scale"]
    for task in ("raise", "lower"):
        assert runs["range"]["stick_coverage"][task] > runs["scale"]["stick_coverage"][task]
    a, b = (TrainedModel.from_folder(tmp_path / s) for s in ("scale", "range"))
    q, emb = ds.demos[0].q[5][None], bank_for(ds).embeddings[0]
    assert np.allclose(b.decode(q, np.zeros((1, 2)), emb), a.decode(q, np.zeros((1, 2)), emb))  # z = 0 either way
    assert not np.allclose(b.decode(q, np.full((1, 2), 0.7), emb), a.decode(q, np.full((1, 2), 0.7), emb))
    with pytest.raises(LilaError, match="latent dim 2|latent-dim 2"):
        Trainer(ds, bank_for(ds), Recipe(latent_dim=3, stick="range", epochs=1))
    meta = json.loads((tmp_path / "range" / "model.json").read_text())
    meta["stick_map"]["tasks"]["raise"]["reach"][3] = float("nan")
    (tmp_path / "range" / "model.json").write_text(json.dumps(meta))
    with pytest.raises(LilaError, match="stick_map"):  # a corrupt map is refused when the model loads
        TrainedModel.from_folder(tmp_path / "range")
    from lila_models.stick import StickMap

    for broken in ({**meta["stick_map"], "sectors": 0}, {**meta["stick_map"], "tasks": []}, {"kind": "range"}):
        with pytest.raises(LilaError, match="stick_map"):
            StickMap(broken)


@pytest.mark.parametrize("arch", ["lila-odd", "nolang-odd"])
def test_an_odd_decoder_undoes_a_motion_with_the_opposite_input_exactly(tmp_path, arch):
    trained, bank, ds = train_small(arch=arch, latent=2, epochs=3)
    model = TrainedModel.from_folder(folder.save(trained, bank, ds.data_hz, tmp_path / "m", ds.tasks), arch)
    assert model.conditioned == (arch == "lila-odd")
    q = np.stack([d.q[7] for d in ds.demos])
    z = np.random.default_rng(0).uniform(-1, 1, (len(q), 2))
    emb = bank.embeddings[0] if model.conditioned else None
    ahead, back = model.decode(q, z, emb), model.decode(q, -z, emb)
    assert np.abs(ahead).max() > 1e-4 and np.array_equal(ahead, -back)  # bit for bit: negation is exact
    assert np.all(model.decode(q, np.zeros_like(z), emb) == 0.0)
    plain, _, _ = train_small(arch=arch.removesuffix("-odd"), latent=2, epochs=3)
    plain_model = TrainedModel.from_folder(folder.save(plain, bank, ds.data_hz, tmp_path / "p", ds.tasks))
    # the paper's decoder is odd only as far as training made it
    assert not np.allclose(plain_model.decode(q, z, emb), -plain_model.decode(q, -z, emb), atol=1e-5)


def test_the_bundled_models_decode_bit_for_bit_as_they_did():
    """The bundled models' decoding at fixed states and inputs hashes to what it did when the default session's
    figures (docs/getting-started.md) were measured: a rewrite of the decoder that is equal in exact arithmetic but
    rounds differently (the first layer split into its state and latent halves did) changes every closed-loop
    session. Regenerated models, or another CPU's kernels, change the hashes: measure the figures again."""
    import hashlib

    from conftest import ROOT

    home = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    q = home + np.linspace(-0.2, 0.2, 7)[:, None] * np.ones(7)
    z = np.stack([np.cos(np.arange(7)), np.sin(np.arange(7))], 1) * 0.7
    digests = {}
    for arch in ("lila", "nolang"):
        model = TrainedModel.from_folder(ROOT / "robots" / "lila_panda_bullet" / "models" / arch)
        v = model.decode(q, z, model.bank.embeddings[0] if model.conditioned else None)
        digests[arch] = hashlib.sha256(v.astype(np.float64).tobytes()).hexdigest()[:16]
    # the bundle of issue 32 (recipe paper-odd, make models' first-ranked of five), paced (`lila pace`: gains 2.385,
    # 2.078); unpaced it hashed to lila e87173898d83d0c2, nolang 0ca0871e6b77bb1b; the one before (recipe ours) to
    # lila 6e960206d66eda15, nolang 3dbbaa0ff15b7686
    # (torch's oneDNN rounds otherwise with AVX-512: conftest.py holds it to AVX2, tests/README.md)
    assert digests == {"lila": "ea70f542d1dd4bd0", "nolang": "3bd37507f8147134"}, \
        f"{digests} with ONEDNN_MAX_CPU_ISA={os.environ.get('ONEDNN_MAX_CPU_ISA', 'unset')}"


def test_training_at_the_release_rate_takes_every_other_state():
    from lila_models.commands import at_rate

    from lila_core import ConfigError

    ds = synthetic()
    ds.demos[0].gripper = np.array([7, 30, 39])  # closed from step 7 on, open from 30, closed at the last (39)
    slow = at_rate(ds, 10.0)
    assert slow.data_hz == 10.0 and len(slow.demos) == len(ds.demos)
    # kept states are the old steps 0, 2, …, 38: closed from old step 8 (new 4), open from 30 (15), and the change
    # at the very end lands on the last kept state (19)
    assert np.array_equal(slow.demos[0].q, ds.demos[0].q[::2]) and slow.demos[0].gripper.tolist() == [4, 15, 19]
    assert slow.demos[0].utterances == ds.demos[0].utterances and ds.data_hz == 20.0  # the dataset is left alone
    with pytest.raises(ConfigError, match="whole steps"):
        at_rate(ds, 15.0)


def test_lila_learns_language_conditioned_directions(tmp_path):
    trained, bank, ds = train_small(arch="lila", epochs=30)
    model = TrainedModel.from_folder(folder.save(trained, bank, ds.data_hz, tmp_path / "m", ds.tasks))
    raise_emb = bank.embeddings[bank.utterances.index("lift it")]
    lower_emb = bank.embeddings[bank.utterances.index("lower it")]
    up = [model.decode(np.array([[0.4, 0.0, 0.0]]), np.array([[z]]), raise_emb)[0] for z in (1.0, -1.0)]
    down = [model.decode(np.array([[0.0, -0.4, 0.0]]), np.array([[z]]), lower_emb)[0] for z in (1.0, -1.0)]
    # one input axis, two meanings: the stronger direction moves joint 0 for "raise", joint 1 for "lower"
    strong_up = max(up, key=np.linalg.norm)
    strong_down = max(down, key=np.linalg.norm)
    assert abs(strong_up[0]) > 3 * abs(strong_up[1]) and abs(strong_down[1]) > 3 * abs(strong_down[0])
    assert np.sign(up[0][0]) != np.sign(up[1][0])  # and the other direction of the stick goes back

def crossing(n_demos=6, t=40, seed=0) -> Dataset:
    """One task on a 3-joint arm whose demonstrations cross the same postures two ways: empty-handed along joint 0,
    holding the object (the gripper closed from the first step) along joint 1, both through the middle."""
    rng = np.random.default_rng(seed)
    demos = []
    for k in range(n_demos):
        held = k % 2 == 1
        q = np.zeros((t, 3))
        q[:, 1 if held else 0] = np.linspace(-0.5, 0.5, t)
        q += rng.normal(0, 0.002, q.shape)
        demos.append(Demo("fetch", q, ["fetch it"], gripper=np.array([0] if held else [], dtype=np.int64)))
    return Dataset(demos, 20.0)


def test_a_decoder_that_reads_the_hand_moves_a_posture_as_the_hand_needs(tmp_path):
    """lila train --hand: where the arm passes the same postures empty-handed and holding the object, one stick
    axis drives joint 0 with the hand open and joint 1 with it closed; without the hand's state the decoder can
    serve one of the two there. The controller tells the model the hand's state from the gripper's opening."""
    from lila_latent.controller import LearnedConfig, LilaController

    from lila_core import Grounded, InputFrame, RobotState

    ds = crossing()
    bank = bank_for(ds)
    models = {}
    for hand in (True, False):
        recipe = Recipe(arch="lila-odd", latent_dim=1, epochs=30, seed=0, group_size=64, groups_per_batch=4,
                        windows=4, hand=hand)
        models[hand] = folder.save(Trainer(ds, bank, recipe).run(progress=False), bank, ds.data_hz,
                                   tmp_path / str(hand), ds.tasks)
    model = TrainedModel.from_folder(models[True])
    assert model.reads_hand and not TrainedModel.from_folder(models[False]).reads_hand
    q, z, emb = np.zeros((1, 3)), np.ones((1, 1)), bank.embeddings[0]
    empty, holding = (model.decode(q, z, emb, np.array([h]))[0] for h in (0.0, 1.0))
    assert abs(empty[0]) > 3 * abs(empty[1]) and abs(holding[1]) > 3 * abs(holding[0])
    with pytest.raises(LilaError, match="hand"):
        model.decode(q, z, emb)
    with pytest.raises(LilaError, match="2 flags for 1 states"):
        model.decode(q, z, emb, np.array([0.0, 1.0]))
    plain = TrainedModel.from_folder(models[False]).decode(q, z, emb)[0]
    assert min(abs(plain[0]), abs(plain[1])) < 0.5 * np.linalg.norm(plain)  # one phase's joint left behind
    controller = LilaController(LearnedConfig(model=models[True]))
    grounded = Grounded("fetch it", "fetch it", emb, "fetch", 1.0, True)
    frame = InputFrame(axes=(1.0,), events=frozenset())
    at = lambda width: RobotState(q=np.zeros(3), dq=np.zeros(3), ee_pose=np.zeros(7), gripper=width, t=0.0)  # noqa: E731
    opened, closed = (controller.act(at(w), frame, grounded).joint_velocity for w in (0.08, 0.01))
    assert np.allclose(opened, model.decode(q, z, emb, np.array([0.0]))[0])
    assert np.allclose(closed, model.decode(q, z, emb, np.array([1.0]))[0])
    meta = json.loads((models[True] / "model.json").read_text())
    (models[True] / "model.json").write_text(json.dumps({**meta, "hand": "yes"}))
    with pytest.raises(LilaError, match="hand must be"):
        TrainedModel.from_folder(models[True])



def test_corrupt_or_mismatched_folders_fail_clearly(tmp_path):
    trained, bank, ds = train_small()
    out = folder.save(trained, bank, ds.data_hz, tmp_path / "m", ds.tasks)
    meta = json.loads((out / "model.json").read_text())
    with pytest.raises(LilaError, match="not 'nolang'"):
        TrainedModel.from_folder(out, "nolang")
    (out / "model.json").write_text(json.dumps({**meta, "hidden_dim": 31}))
    with pytest.raises(LilaError, match="does not match"):
        TrainedModel.from_folder(out)
    (out / "model.json").write_text(json.dumps({k: v for k, v in meta.items() if k != "state_std"}))
    with pytest.raises(LilaError, match="missing field"):
        TrainedModel.from_folder(out)
    (out / "model.json").write_text(json.dumps(meta))
    (out / "model.safetensors").write_bytes(b"\x00" * 64)
    with pytest.raises(LilaError, match="corrupt weights"):
        TrainedModel.from_folder(out)
    with pytest.raises(LilaError, match="not a model folder"):
        TrainedModel.from_folder(tmp_path)


def test_lila_train_cli(cli, tmp_path):
    synthetic().save(tmp_path / "ds")
    res = cli("lila", "train", "--data", str(tmp_path / "ds"), "--arch", "nolang", "--latent-dim", "2",
              "--epochs", "2", "--group-size", "32", "--out", str(tmp_path / "m"), "--json", timeout=300)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert {"train_loss", "val_loss", "epochs", "samples_per_epoch", "seconds", "samples_per_s"} <= set(out)
    assert out["epochs"] == 2 and out["samples_per_epoch"] > 0
    assert f"{out['samples_per_epoch']} of them per epoch" in res.stderr  # the log and the JSON count alike
    bad = cli("lila", "train", "--data", str(tmp_path / "nothing"), "--out", str(tmp_path / "x"))
    assert bad.returncode == 2 and "not a dataset" in bad.stderr  # a wrong argument: a usage error
    policy = cli("lila", "train", "--data", str(tmp_path / "ds"), "--arch", "imitation", "--reverse", "--out",
                 str(tmp_path / "p"))
    assert policy.returncode == 2 and "--reverse is for latent-action models" in policy.stderr
    assert not (tmp_path / "p").exists()


def test_lila_train_says_when_nothing_is_held_out_for_validation(cli, tmp_path):
    synthetic(n_demos=2).save(tmp_path / "ds")  # one demonstration of each task: none can be held out
    res = cli("lila", "train", "--data", str(tmp_path / "ds"), "--arch", "nolang", "--latent-dim", "2",
              "--epochs", "1", "--group-size", "16", "--out", str(tmp_path / "m"), "--json", timeout=300)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["val_loss"] is None
    assert "no demonstration is held out for validation" in res.stderr and "lower, raise have only one" in res.stderr


def test_learned_controller_holds_still_without_an_accepted_instruction(tmp_path):
    from lila_latent.controller import LearnedConfig, LilaController

    from lila_core import Grounded, InputFrame, RobotState

    trained, bank, ds = train_small(arch="lila", epochs=4)
    out = folder.save(trained, bank, ds.data_hz, tmp_path / "m", ds.tasks)
    ctl = LilaController(LearnedConfig(model=out))
    assert ctl.needs_language and ctl.input_axes == 1
    state = RobotState(q=np.array([0.3, 0.0, 0.0]), dq=np.zeros(3), ee_pose=np.zeros(7), gripper=0.0, t=0.0)
    i = bank.utterances.index("lift it")
    accepted = Grounded("raise it", "lift it", bank.embeddings[i], "raise", 0.9, True)
    refused = Grounded("make tea", "lift it", bank.embeddings[i], "raise", 0.1, False)
    push = InputFrame(axes=(1.0,))
    assert np.any(ctl.act(state, push, accepted).joint_velocity)
    assert not np.any(ctl.act(state, push, refused).joint_velocity)
    assert not np.any(ctl.act(state, push, None).joint_velocity)
    assert not np.any(ctl.act(state, InputFrame(axes=(0.0,)), accepted).joint_velocity)
    batch = ctl.preview_many(state, [push, InputFrame(axes=(-1.0,)), InputFrame(axes=(0.0,))], accepted)
    assert np.allclose(batch[0].joint_velocity, ctl.preview(state, push, accepted).joint_velocity, atol=1e-5)
    assert not np.any(batch[2].joint_velocity)
