"""``lila train`` and ``lila bench train``."""
from __future__ import annotations

import argparse
import logging
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lila_core import ConfigError, LilaError
from lila_core.cli.common import EXIT_OK, print_json
from lila_core.datasets import Dataset
from lila_core.plugins import registry

from .banks import dataset_bank, embedding_grounding

if TYPE_CHECKING:
    from .samples import Kinematics  # torch loads on first use, not when the command is listed

#: the architectures `lila bench train` trains (a tool-space decoder needs a robot's kinematics, which it has not)
BENCH_ARCHS = ("lila", "nolang", "imitation", "lila-odd", "nolang-odd")

log = logging.getLogger("lila.train")
REPORT = ("train_loss", "val_loss", "epochs", "samples_per_epoch", "seconds", "samples_per_s")


def recipe_from(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    from .train import Recipe

    r = Recipe(arch=args.arch, seed=args.seed, latent_dim=0 if args.arch == "imitation" else 2)
    for name in ("latent_dim", "epochs", "lr", "windows", "group_size", "groups_per_batch", "hidden", "schedule",
                 "noise_std", "rounds", "reverse", "stick", "robot", "hand"):
        value = getattr(args, name, None)
        if value is not None:
            setattr(r, name, value)
    if r.reverse and not r.has_latent():  # a policy would learn a motion and its undoing from one state: zero
        raise ConfigError("--reverse is for latent-action models (lila, nolang): a policy cannot tell a window "
                          "from its reverse")
    if r.stick == "range" and r.has_latent() and r.latent_dim != 2:
        raise ConfigError("--stick range maps a 2-axis stick: it needs --latent-dim 2")
    if r.hand and not r.has_latent():
        raise ConfigError("--hand is for latent-action models: a policy has no stick to share between phases")
    if r.epochs < 1 or r.latent_dim < 0 or r.lr <= 0 or r.windows < 1 or r.group_size < 1:
        raise ConfigError("--epochs, --windows, --group-size must be ≥ 1, --latent-dim ≥ 0 and --lr > 0")
    return r


def trainable_network(arch: str):  # type: ignore[no-untyped-def]
    """The ``network`` callable an installed plugin registered for ``arch``; a ConfigError naming the choices."""
    reg = registry()
    component = reg.find("models", arch)
    trainable = [n for n in reg.names("models") if "network" in reg.get("models", n).extras]
    if component is None or "network" not in component.extras:
        what = "is not installed" if component is None else "registers no network to train"
        raise ConfigError(f"--arch: {arch!r} {what}; trainable architectures: {', '.join(trainable) or 'none'}")
    return component.extras["network"]


def at_rate(dataset: Dataset, hz: float) -> Dataset:
    """The demonstrations at ``hz``, every k-th state (the original release recorded a state every 0.1 s; ours
    are at the loop's 20 Hz, so the windows 1..10 span half the time); a gripper change at the step it falls in."""
    k = dataset.data_hz / hz if hz > 0 else 0.0
    if hz <= 0 or abs(k - round(k)) > 1e-6 or round(k) < 1:
        raise ConfigError(f"--data-hz {hz:g}: the dataset is at {dataset.data_hz:g} Hz; give a rate it divides into "
                          f"whole steps (e.g. {dataset.data_hz / 2:g})")
    k = int(round(k))
    # a change at step i holds from i on: at the first kept state at or after it, ceil(i / k)
    demos = [replace(d, q=d.q[::k], dq=None if d.dq is None else d.dq[::k],
                     gripper=np.minimum(-(-np.asarray(d.gripper, dtype=np.int64) // k), (len(d.q) - 1) // k))
             for d in dataset.demos]
    return replace(dataset, demos=demos, data_hz=dataset.data_hz / k)


def kinematics_of(robot_name: str, dataset: Dataset) -> tuple[Kinematics, Callable[[], None]]:
    """The kinematics of an installed robot, for a decoder of the tool's motion, and a function that closes the
    robot; a ConfigError when it cannot be the arm the demonstrations were recorded on."""
    from lila_core.assemble import robot_and_scene
    from lila_core.modelfolder import joints_off

    robot, _, _ = robot_and_scene(registry(), None, robot_name)
    why = None
    if robot.dof != dataset.dof:
        why = f"it has {robot.dof} joints, the demonstrations {dataset.dof}"
    elif robot.forward(np.zeros(robot.dof)) is None or robot.jacobian(np.zeros(robot.dof)) is None:
        why = "it has no kinematics (forward and jacobian) to learn the tool's motion with"
    elif dataset.joint_range is not None and joints_off(dataset.joint_range, robot.limits()):
        log.warning("--robot %s: its joint limits differ from those the demonstrations were recorded with; its "
                    "kinematics are used anyway, and the model keeps the demonstrations' limits (a controller "
                    "refuses it on this robot unless controller.force=true)", robot_name)
    if why is not None:
        robot.close()
        raise ConfigError(f"--robot {robot_name}: {why}")

    def kinematics(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(robot.forward(q)), np.asarray(robot.jacobian(q))
    return kinematics, robot.close


def train(args: argparse.Namespace) -> int:
    from . import folder
    from .nets import ARCHS, TOOL
    from .train import Trainer

    if args.out is None:
        raise ConfigError("--out: required (the model folder to write)")
    if (args.arch in TOOL) != bool(args.robot):
        raise ConfigError(f"--robot: {'required' if args.arch in TOOL else 'only'} for a decoder of the tool's "
                          f"motion ({', '.join(TOOL)}): the arm whose kinematics turn the demonstrations' joint "
                          "motions into the tool's")
    if args.threads is not None:
        if args.threads < 1:
            raise ConfigError("--threads: give 1 or more")
        import torch

        torch.set_num_threads(args.threads)
    network = trainable_network(args.arch)
    if args.hand and args.arch not in ARCHS:
        raise ConfigError(f"--hand: only the built-in latent-action architectures read the hand's state; "
                          f"{args.arch!r} is a plugin's")
    grounding = embedding_grounding(args.grounding, args.embedding_model)
    try:
        dataset = Dataset.load(Path(args.data))
    except LilaError as exc:  # no dataset there, or one that cannot be read: the argument is wrong
        raise ConfigError(f"--data: {exc}") from None
    if args.data_hz is not None:
        dataset = at_rate(dataset, args.data_hz)
    kinematics, close = kinematics_of(args.robot, dataset) if args.robot else (None, lambda: None)
    try:
        bank = dataset_bank(dataset, grounding, args.embedding_model)
        trainer = Trainer(dataset, bank, recipe_from(args), network, kinematics)
    finally:
        close()
    log.info("%d training samples from %d demonstrations (%d held out), %d of them per epoch in whole groups of "
             "one utterance, built in %.1f s", len(trainer.train), trainer.n_train_demos, trainer.n_val_demos,
             trainer.samples_per_epoch, trainer.build_s)
    alone = sorted(t for t, demos in dataset.by_task().items() if len(demos) < 2)
    if alone and trainer.n_val_demos == 0:
        log.warning("no demonstration is held out for validation (val_loss stays '-'): a task needs 2 or more "
                    "demonstrations to give one up, and %s %s only one", ", ".join(alone),
                    "has" if len(alone) == 1 else "have")
    elif alone:
        log.info("%s: one demonstration each, all in training (none of theirs held out)", ", ".join(alone))
    trained = trainer.run(progress=True)
    out = folder.save(trained, bank, dataset.data_hz, Path(args.out), dataset.tasks, dataset.joint_range)
    m = trained.metrics
    log.info("trained %s%s in %.1f s (%.0f samples/s): train %.3e, val %s -> %s", args.arch,
             " (reading the hand's state)" if trained.recipe.hand else "", m["seconds"], m["samples_per_s"],
             m["train_loss"], "-" if m["val_loss"] is None else f"{m['val_loss']:.3e}", out)
    if args.json:
        print_json({**{k: m[k] for k in REPORT}, "build_s": m["build_s"], "out": str(out)})
    return EXIT_OK


def add_recipe_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--arch", default="lila", help="an installed architecture: lila (FiLM CAE), nolang (CAE), "
                                                  "imitation, lila-odd and nolang-odd (their decoders odd in z: "
                                                  "opposite inputs, opposite motions), lila-tool and nolang-tool "
                                                  "(odd decoders of the tool's motion, driven through end-effector "
                                                  "control's QP; need --robot), or one a plugin registers "
                                                  "(see `lila plugins`)")
    p.add_argument("--robot", help="for lila-tool / nolang-tool: the robot whose kinematics give the tool's motion "
                                   "along the demonstrations (e.g. panda-bullet)")
    p.add_argument("--latent-dim", type=int, help="latent (joystick) dimensions (default 2; 0 for imitation)")
    p.add_argument("--epochs", type=int, help="passes over the augmented set (default 20)")
    p.add_argument("--seed", type=int, default=0, help="seed: same data + seed = same model")
    p.add_argument("--lr", type=float, help="Adam learning rate (default 0.01)")
    p.add_argument("--windows", type=int, help="window-consistency augmentation: w = 1..W (default 10)")
    p.add_argument("--hidden", type=int, help="hidden width (default 30)")
    p.add_argument("--noise-std", type=float, help="state-noise augmentation σ in rad (default 0.01, as in the paper)")
    p.add_argument("--reverse", action="store_true", default=None,
                   help="also train on every window run backwards, so an input's opposite undoes its motion")
    p.add_argument("--hand", action="store_true", default=None,
                   help="latent-action models: encoder and decoder also read the hand's state (closed or open, from "
                        "the demonstrations' gripper), so a posture passed empty-handed and again holding the object "
                        "can move differently; at control time the hand counts as closed while the gripper opens "
                        "less than controller.hand_closed_below_m (0.06 m)")
    p.add_argument("--rounds", type=int, help="augmentation rounds, each with fresh noise (default 1; 3 for imitation)")
    p.add_argument("--group-size", type=int, help="samples per utterance group (default 512)")
    p.add_argument("--groups-per-batch", type=int, help="utterance groups per gradient step (default 16)")
    p.add_argument("--embedding-model", default="default", help="sentence-transformers model (default: embedded)")
    p.add_argument("--grounding", help="the grounding plugin that embeds the utterances (default: the one installed)")
    p.add_argument("--schedule", choices=["cosine", "constant"], help="learning-rate schedule (default cosine)")
    p.add_argument("--stick", choices=["scale", "range"],
                   help="where the stick sends the decoder: scale (±1 is the 95th percentile of |z|, the paper's) or "
                        "range (each task's latents whitened, the stick's rim at their median radius in each "
                        "direction, never where training put none; latent dim 2) (default scale)")


def add(cli) -> None:  # type: ignore[no-untyped-def]
    p = cli.add_command("train", help="train a LILA, no-language or imitation model on a dataset",
                        description="Trains on a dataset folder (from `lila import-lila` or `lila demos`) and "
                                    "writes a model folder (model.safetensors + model.json with the exemplar bank).")
    p.add_argument("--data", required=True, metavar="DIR", help="dataset folder")
    p.add_argument("--out", metavar="DIR", help="model folder to write")
    p.add_argument("--json", action="store_true", help="losses and speed as JSON on stdout")
    p.add_argument("--threads", type=int, metavar="N",
                   help="CPU threads to train with (default: torch's, one per core); 1 beside other heavy work: two "
                        "threads sharing two busy cores trained about 20 times slower here than one")
    p.add_argument("--data-hz", type=float, metavar="HZ",
                   help="train on every k-th state, at this rate (default: the dataset's own; the original release "
                        "is at 10 Hz, `lila demos` at the loop's 20)")
    add_recipe_arguments(p)
    p.set_defaults(handler=train)
    b = cli.add_bench("train", help="training speed: vectorised trainer vs. a per-sample pipeline",
                      description="Trains on the real release (or --data) with the vectorised trainer, then runs "
                                  "the per-sample pipeline on the same data for --reference-seconds.")
    b.add_argument("--data", help="dataset or release folder (default: lila-demonstrations-mturk in $LILA_DATA, or in "
                        "data/lila-release/data, the README's clone of the original release)")
    b.add_argument("--arch", default="lila", choices=BENCH_ARCHS)
    b.add_argument("--epochs", type=int, default=20, help="epochs of the vectorised recipe (default: the full 20)")
    b.add_argument("--reference-seconds", type=float, default=30.0,
                   help="time the per-sample pipeline for this long (0 skips it)")
    b.add_argument("--reference-epochs", type=int, default=0,
                   help="instead train the per-sample pipeline this many full epochs and report its validation "
                        "loss (about 11 minutes an epoch on the real data)")
    b.add_argument("--threads", type=int, default=2)
    b.add_argument("--grounding", help="the grounding plugin that embeds the utterances (default: the one installed)")
    b.add_argument("--json", action="store_true")
    b.set_defaults(handler=_bench_train)


def _bench_train(args: argparse.Namespace) -> int:
    from .bench import bench_train

    return bench_train(args)
