"""Vectorised training: the augmented set lives in tensors, batches are groups of samples sharing an utterance.

Recipe defaults follow the paper's code (Adam, lr 0.01, 20 epochs, windows 1..10, σ = 0.01, z = 0 weight 10,
hidden 30); the validation split is by demonstration (the last 10 % of each task's demonstrations).
"""
from __future__ import annotations

import logging
import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import torch
from tqdm import tqdm

from lila_core import LilaError, NetworkSpec
from lila_core.bank import ExemplarBank
from lila_core.datasets import Dataset, Demo

from . import stick
from .nets import CONDITIONED, ODD, TOOL
from .samples import Kinematics, Samples, build_samples, epoch_groups
from .stick import StickMap

log = logging.getLogger("lila.train")

#: the grid for where each task's training latents fall (cells per axis over ±its latents' SUPPORT_QUANTILE of |z|
#: per axis), the share of a task's samples that puts a cell in the support (a few stray samples do not), and the
#: stick positions per axis stick_coverage is measured at
SUPPORT_GRID, SUPPORT_QUANTILE, SUPPORT_SHARE, COVERAGE_GRID = 15, 0.995, 0.002, 41


@dataclass
class Recipe:
    arch: str = "lila"
    latent_dim: int = 2
    hidden: int = 30
    epochs: int = 20
    lr: float = 0.01
    windows: int = 10
    noise_std: float = 0.01
    reverse: bool = False  # add every window run backwards (samples.build_samples)
    rounds: int | None = None  # augmentation rounds; None: 1, or 3 for a policy (imitation) as in the paper
    zaug_weight: float = 10.0
    group_size: int = 512
    groups_per_batch: int = 16
    val_fraction: float = 0.1
    schedule: str = "cosine"  # "cosine": anneal lr to 0 over the run; "constant": the original code's
    stick: str = "scale"  # "scale": ±1 is the 95th percentile of |z| (the paper's); "range": stick.fit's map
    seed: int = 0
    robot: str | None = None  # the arm whose kinematics a tool-space decoder learned its targets with (provenance)
    hand: bool = False  # the decoder also reads the hand's state (closed or open): nets.LatentAutoencoder's hand

    #: architectures without a latent input (policies) have no latent scale
    def has_latent(self) -> bool:
        return self.latent_dim > 0 and self.arch != "imitation"

    def augmentation_rounds(self) -> int:
        return self.rounds if self.rounds is not None else (1 if self.has_latent() else 3)

    def effective_windows(self) -> int:
        """Windows w = 1..W for every architecture, policies included, as the original imitation dataset builds
        them: with one window the target q[t+1] − (q[t] + ε) is mostly the σ = 0.01 rad noise (a step moves
        about 0.005 rad), and the policy learns the noise floor, not the motion."""
        return self.windows


@dataclass
class Trained:
    net: torch.nn.Module
    recipe: Recipe
    state_dim: int
    state_mean: np.ndarray
    state_std: np.ndarray
    latent_scale: np.ndarray
    metrics: dict = field(default_factory=dict)
    latent_support: dict | None = None  # Trainer.latent_support; None for a policy
    stick_map: dict | None = None  # stick.fit's, for Recipe.stick == "range"
    stick_coverage: dict[str, float] | None = None  # Trainer.stick_coverage; None for a policy
    tool_std: np.ndarray | None = None  # a tool-space decoder's per-axis action scale (Trainer.tool_std)


def support_cells(in_box: np.ndarray, grid: int) -> np.ndarray:
    """Each row's flat cell index on a ``grid``-wide grid over [-1, 1] per axis, or −1 outside it."""
    inside = np.all(np.abs(in_box) <= 1.0, axis=1)
    cell = np.clip(((in_box + 1.0) / 2.0 * grid).astype(int), 0, grid - 1)
    flat = np.ravel_multi_index(tuple(cell.T), (grid,) * in_box.shape[1])
    return np.where(inside, flat, -1)


def split_by_demo(dataset: Dataset, val_fraction: float) -> tuple[list[Demo], list[Demo]]:
    train, val = [], []
    for demos in dataset.by_task().values():
        n_val = int(round(len(demos) * val_fraction)) if len(demos) > 1 else 0
        n_val = max(1, n_val) if val_fraction > 0 and len(demos) > 1 else n_val
        train += demos[: len(demos) - n_val]
        val += demos[len(demos) - n_val:]
    return train, val


class Trainer:
    """Trains any architecture's network (``network(spec)``, a ``lila_core.TrainableNetwork``) on the
    vectorised samples; the built-ins pass their own builders exactly as a plugin's are passed."""

    def __init__(self, dataset: Dataset, bank: ExemplarBank, recipe: Recipe, network=None,  # type: ignore[no-untyped-def]
                 kinematics: Kinematics | None = None):
        """``kinematics``: the arm's, for a decoder of the tool's motion (``nets.TOOL``), which learns the tool's
        motions along the demonstrations instead of the joints'."""
        if not all(d.utterances for d in dataset.demos):
            raise LilaError("every demonstration needs at least one utterance to train on")
        if recipe.stick not in ("scale", "range"):
            raise LilaError(f"stick map {recipe.stick!r}: give scale or range")
        if recipe.stick == "range" and recipe.has_latent() and recipe.latent_dim != 2:
            raise LilaError("the range stick map needs --latent-dim 2")
        self.recipe, self.bank = recipe, bank
        self.odd = recipe.arch in ODD
        self.net_conditioned = recipe.arch in CONDITIONED
        if (recipe.arch in TOOL) != (kinematics is not None):
            raise LilaError(f"a {recipe.arch} model {'needs' if recipe.arch in TOOL else 'takes no'} the arm's "
                            "kinematics (lila train --robot: a decoder of the tool's motion learns it from them)")
        torch.manual_seed(recipe.seed)
        t0 = time.perf_counter()
        train, val = split_by_demo(dataset, recipe.val_fraction)
        self.n_train_demos, self.n_val_demos = len(train), len(val)
        w, r = recipe.effective_windows(), recipe.augmentation_rounds()
        self.train = build_samples(train, bank, w, r, recipe.noise_std, recipe.seed, recipe.reverse, kinematics,
                                   recipe.hand)
        self.val = (build_samples(val, bank, w, 1, recipe.noise_std, recipe.seed + 1, recipe.reverse, kinematics,
                                  recipe.hand) if val else None)
        states = self.train.clean
        self.mean = states.mean(0)
        self.std = states.std(0).clamp_min(1e-3)
        probe = torch.arange(0, len(self.train), max(1, len(self.train) // 50000))  # ~50k evenly spread samples
        sample_actions = self.train.actions(probe, self.train.states(probe))
        self.action_scale = float(1.0 / sample_actions.abs().mean().clamp_min(1e-6))
        #: a tool's motion mixes metres and radians: each axis is learned in units of its own spread, both as the
        #: encoder's input and as the decoder's target (the model multiplies it back)
        self.tool_std = sample_actions.std(0).clamp_min(1e-6) if kinematics is not None else None
        self.embeddings = torch.from_numpy(bank.embeddings)
        if network is None:
            from .nets import network as builtin

            network = builtin(recipe.arch)
        self.state_dim = dataset.dof
        self.net = network(NetworkSpec(dataset.dof, recipe.latent_dim if recipe.has_latent() else 0,
                                       recipe.hidden, bank.dim, recipe.hand))
        self.opt = torch.optim.Adam(self.net.parameters(), lr=recipe.lr, foreach=True)
        self.sched: torch.optim.lr_scheduler.LRScheduler | None = None
        smallest = min(hi - lo for lo, hi in self.train.bounds.values())
        self.group = max(1, min(recipe.group_size, smallest))
        self.build_s = time.perf_counter() - t0

    def _inputs(self, samples: Samples, idx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        noisy = samples.states(idx)
        a = samples.actions(idx, noisy)
        s = (noisy - self.mean) / self.std
        if samples.hand is not None:
            s = torch.cat([s, samples.hands(idx)], -1)
        if self.tool_std is not None:
            a = a / self.tool_std
            return s, a, a
        return s, a * self.action_scale, a

    def _losses(self, samples: Samples, idx: torch.Tensor, owners: torch.Tensor):
        s, a_in, a = self._inputs(samples, idx)
        zero_rows = max(1, math.ceil(idx.shape[1] / self.recipe.effective_windows()))
        return self.net.losses(s, a_in, a, self.embeddings[owners], zero_rows)

    def epoch(self, generator: torch.Generator, bar: tqdm | None = None) -> tuple[float, int]:
        self.net.train()
        groups, owners = epoch_groups(self.train, self.group, generator)
        k = self.recipe.groups_per_batch
        total, seen = 0.0, 0
        for b in range(0, len(groups), k):
            idx, own = groups[b:b + k], owners[b:b + k]
            recon, zero = self._losses(self.train, idx, own)
            loss = recon + self.recipe.zaug_weight * zero
            self.opt.zero_grad(set_to_none=True)
            loss.backward()
            self.opt.step()
            if self.sched is not None:
                self.sched.step()
            n = idx.numel()
            total += float(recon.detach()) * n
            seen += n
            if bar is not None:
                bar.update(n)
        return total / max(seen, 1), seen

    @torch.no_grad()
    def validate(self) -> float | None:
        if self.val is None:
            return None
        self.net.eval()
        gen = torch.Generator().manual_seed(self.recipe.seed + 7)
        groups, owners = epoch_groups(self.val, min(self.group, min(hi - lo for lo, hi in self.val.bounds.values())),
                                      gen)
        total, n = 0.0, 0
        for b in range(0, len(groups), 64):
            idx, own = groups[b:b + 64], owners[b:b + 64]
            recon, _ = self._losses(self.val, idx, own)
            total += float(recon) * idx.numel()
            n += idx.numel()
        return total / max(n, 1)

    @torch.no_grad()
    def _latents(self) -> tuple[torch.Tensor, torch.Tensor]:
        """The encoder's latents of 20,000 training samples drawn once per recipe seed, and their utterances."""
        self.net.eval()
        gen = torch.Generator().manual_seed(self.recipe.seed + 11)
        idx = torch.randint(0, len(self.train), (min(len(self.train), 20000),), generator=gen)
        s, a_in, _ = self._inputs(self.train, idx)
        z = self.net.latents(s.unsqueeze(1), a_in.unsqueeze(1), self.embeddings[self.train.utt[idx]]).squeeze(1)
        return z, self.train.utt[idx]

    def latent_scale(self, z: torch.Tensor) -> np.ndarray:
        """The 95th percentile of |z| over training samples: joystick ±1 maps to ± this."""
        return np.maximum(torch.quantile(z.abs(), 0.95, dim=0).numpy(), 1e-3)

    def latent_support(self, z: np.ndarray, tasks: np.ndarray) -> dict:
        """Where each task's training latents fall: the cells of a SUPPORT_GRID-wide grid over the box holding
        nearly all of them (``extent``, per axis) that hold at least SUPPORT_SHARE of them (for a decoder odd in z,
        of the latents and their mirror images: it has seen −z wherever it saw z)."""
        cells, extent = {}, {}
        for task in sorted(set(tasks.tolist())):
            mine = z[tasks == task]
            mine = np.concatenate([mine, -mine]) if self.odd else mine
            box = np.maximum(np.quantile(np.abs(mine), SUPPORT_QUANTILE, axis=0), 1e-6)
            flat = support_cells(mine / box, SUPPORT_GRID)
            counts = np.bincount(flat[flat >= 0], minlength=SUPPORT_GRID ** z.shape[1])
            cells[task] = [int(i) for i in np.flatnonzero(counts >= SUPPORT_SHARE * len(mine))]
            extent[task] = [float(x) for x in box]
        return {"grid": SUPPORT_GRID, "min_share": SUPPORT_SHARE, "extent": extent, "cells": cells}

    def stick_coverage(self, support: dict, scale: np.ndarray, stick_map: dict | None) -> dict[str, float]:
        """Per task, the share of the stick's square (a COVERAGE_GRID-wide grid of positions) that decodes latents
        inside the task's support: elsewhere the stick asks the decoder for latents it never saw."""
        axis = np.linspace(-1.0, 1.0, COVERAGE_GRID)
        stick = np.stack(np.meshgrid(*(axis,) * len(scale), indexing="ij"), -1).reshape(-1, len(scale))
        mapped = StickMap(stick_map) if stick_map else None
        out = {}
        for task, cells in support["cells"].items():
            z = mapped.latents(stick, [task] * len(stick)) if mapped else stick * scale
            flat = support_cells(z / np.asarray(support["extent"][task]), support["grid"])
            out[task] = float(np.isin(flat, cells).mean())
        return out

    @property
    def samples_per_epoch(self) -> int:
        """The samples an epoch trains on: each utterance's in whole groups (the rest of a group is left out)."""
        return sum(((hi - lo) // self.group) * self.group for lo, hi in self.train.bounds.values())

    def run(self, progress: bool = True) -> Trained:
        gen = torch.Generator().manual_seed(self.recipe.seed)
        per_epoch = self.samples_per_epoch
        if self.recipe.schedule == "cosine":
            steps = self.recipe.epochs * math.ceil(per_epoch / self.group / self.recipe.groups_per_batch)
            self.sched = torch.optim.lr_scheduler.CosineAnnealingLR(self.opt, T_max=max(1, steps))
        show = progress and sys.stderr.isatty()
        bar = tqdm(total=per_epoch * self.recipe.epochs, unit="samples", unit_scale=True, disable=not show,
                   desc=f"training {self.recipe.arch}", file=sys.stderr, dynamic_ncols=True)
        t0 = time.perf_counter()
        train_loss, val_loss, seen = math.nan, None, 0
        history = []
        train_s = 0.0
        for e in range(self.recipe.epochs):
            t_epoch = time.perf_counter()
            train_loss, n = self.epoch(gen, bar)
            train_s += time.perf_counter() - t_epoch
            seen += n
            val_loss = self.validate()
            history.append({"epoch": e + 1, "train_loss": train_loss, "val_loss": val_loss})
            bar.set_postfix(train=f"{train_loss:.2e}", val="-" if val_loss is None else f"{val_loss:.2e}")
            if not show and progress:
                log.info("epoch %d/%d: train %.3e, val %s", e + 1, self.recipe.epochs, train_loss,
                         "-" if val_loss is None else f"{val_loss:.3e}")
            if not math.isfinite(train_loss):
                bar.close()
                raise LilaError(f"training diverged at epoch {e + 1} (loss {train_loss}); try a lower --lr")
        bar.close()
        seconds = time.perf_counter() - t0
        metrics = {"train_loss": train_loss, "val_loss": val_loss, "epochs": self.recipe.epochs,
                   "samples_per_epoch": per_epoch, "seconds": seconds,
                   "samples_per_s": seen / train_s if train_s > 0 else 0.0, "build_s": self.build_s,
                   "train_demos": self.n_train_demos, "val_demos": self.n_val_demos, "history": history}
        out = Trained(net=self.net, recipe=self.recipe, state_dim=self.state_dim, state_mean=self.mean.numpy(),
                      state_std=self.std.numpy(), latent_scale=np.zeros(0), metrics=metrics,
                      tool_std=None if self.tool_std is None else self.tool_std.numpy())
        if self.recipe.has_latent():
            z_t, utt = self._latents()
            z, tasks = z_t.numpy(), np.asarray(self.bank.tasks)[utt.numpy()]
            out.latent_scale = scale = self.latent_scale(z_t)
            out.latent_support = self.latent_support(z, tasks)
            if self.recipe.stick == "range":
                pooled = tasks if self.net_conditioned else np.full(len(tasks), stick.ANY)
                out.stick_map = stick.fit(z, pooled, self.odd)
            out.stick_coverage = self.stick_coverage(out.latent_support, scale, out.stick_map)
        return out
