"""The augmented training set as index tensors, built with numpy in one pass (never one call per sample).

A sample is (state row, window w, noise draw, utterance): its input is the noisy state q[i] + ε, its target the
recomputed action q[i + w] − (q[i] + ε) (and, with ``reverse``, q[i] − (q[i + w] + ε)). Each demonstration's noise
(σ = 0.01 by default) is drawn once per
augmentation round and shared by its windows and utterances, as in the original pipeline.

For a decoder of the tool's motion (``ToolPath``) the target is the same recomputed action in the tool's space:
the tool's motion from q[i] to q[i + w] less what the noise moved it, J(q[i]) ε, to first order (σ is small).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from lila_core.bank import ExemplarBank
from lila_core.datasets import Demo, gripper_closed

#: the arm's kinematics at joint positions q: (tool pose: position + quaternion xyzw, 6×n Jacobian, linear rows
#: first, world frame), as ``RobotBackend.forward`` and ``jacobian`` give them
Kinematics = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass
class ToolPath:
    """The tool's pose and Jacobian at every clean state (the rows of ``Samples.clean``)."""

    position: torch.Tensor  # M×3
    quat: torch.Tensor      # M×4, xyzw
    jacobian: torch.Tensor  # M×6×n

    @classmethod
    def of(cls, clean: np.ndarray, kinematics: Kinematics) -> ToolPath:
        poses, jacs = zip(*(kinematics(q) for q in clean.astype(np.float64)))
        pose = np.asarray(poses, dtype=np.float32)
        return cls(torch.from_numpy(pose[:, :3].copy()), torch.from_numpy(pose[:, 3:7].copy()),
                   torch.from_numpy(np.asarray(jacs, dtype=np.float32)))

    def motion(self, src: torch.Tensor, dst: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """The tool's motion from the noisy state at ``src`` to the clean one at ``dst``: (Δposition, rotation
        vector of R_dst R_srcᵀ) less J(q_src) ε."""
        a, b = self.quat[src], self.quat[dst]
        # b ⊗ a⁻¹ (xyzw): the rotation from a to b, about world axes
        av, aw, bv, bw = -a[..., :3], a[..., 3:], b[..., :3], b[..., 3:]
        v = bw * av + aw * bv + torch.cross(bv, av, dim=-1)
        w = bw * aw - (bv * av).sum(-1, keepdim=True)
        v, w = torch.where(w < 0, -v, v), w.abs()
        norm = v.norm(dim=-1, keepdim=True)
        angle = 2.0 * torch.atan2(norm, w)
        rotvec = v * torch.where(norm > 1e-8, angle / norm.clamp_min(1e-12), torch.full_like(norm, 2.0))
        moved = torch.cat([self.position[dst] - self.position[src], rotvec], -1)
        return moved - (self.jacobian[src] @ noise.unsqueeze(-1)).squeeze(-1)


@dataclass
class Samples:
    clean: torch.Tensor      # M×n clean joint positions of all demonstrations, concatenated
    noise: torch.Tensor      # (F·M)×n noise rows, one block per augmentation round
    src: torch.Tensor        # S: row of the state (into clean)
    noise_row: torch.Tensor  # S: row of its noise (into noise)
    dst: torch.Tensor        # S: row of q[i + w] (into clean)
    utt: torch.Tensor        # S: exemplar index in the bank
    order: torch.Tensor      # S: sample indices sorted by utterance
    bounds: dict[int, tuple[int, int]]  # utterance -> its [start, end) range in ``order``
    tool: ToolPath | None = None  # for a decoder of the tool's motion: its targets are the tool's
    hand: torch.Tensor | None = None  # M: the hand's state at each clean row (1 closed, −1 open), for ``--hand``

    def __len__(self) -> int:
        return int(self.src.shape[0])

    def states(self, idx: torch.Tensor) -> torch.Tensor:
        return self.clean[self.src[idx]] + self.noise[self.noise_row[idx]]

    def hands(self, idx: torch.Tensor) -> torch.Tensor:
        """The hand's state at each sample's state, as a last input column (…×1)."""
        assert self.hand is not None  # built with hand=True
        return self.hand[self.src[idx]].unsqueeze(-1)

    def actions(self, idx: torch.Tensor, noisy: torch.Tensor) -> torch.Tensor:
        if self.tool is not None:
            src = self.src[idx]
            return self.tool.motion(src, self.dst[idx], noisy - self.clean[src])
        return self.clean[self.dst[idx]] - noisy


def build_samples(demos: list[Demo], bank: ExemplarBank, windows: int, rounds: int, noise_std: float,
                  seed: int, reverse: bool = False, kinematics: Kinematics | None = None,
                  hand: bool = False) -> Samples:
    """``reverse`` adds each window run backwards, q[i + w] + ε to q[i]: joint motion undone is motion too, so
    the latent space gains the way back along every demonstration (one input's opposite then undoes it).
    ``kinematics``: the targets are the tool's motions (``ToolPath``), not the joints'. ``hand``: keep the hand's
    state at every row (from the demonstrations' gripper toggles) as an input."""
    rng = np.random.default_rng(seed)
    key = {(u, t): i for i, (u, t) in enumerate(zip(bank.utterances, bank.tasks))}
    clean = np.concatenate([d.q for d in demos]).astype(np.float32)
    m = clean.shape[0]
    noise = (rng.normal(0.0, noise_std, size=(rounds, m, clean.shape[1])) if noise_std > 0
             else np.zeros((rounds, m, clean.shape[1]))).astype(np.float32).reshape(rounds * m, -1)
    src, dst, nrow, utt = [], [], [], []
    offset = 0
    for demo in demos:
        t = len(demo.q)
        ids = np.asarray([key[(u, demo.task)] for u in demo.utterances], dtype=np.int64)
        for w in range(1, windows + 1):
            if t <= w:
                break
            i = np.arange(t - w, dtype=np.int64) + offset
            pairs = [(i, i + w), (i + w, i)] if reverse else [(i, i + w)]
            for r in range(rounds):
                for a, b in pairs:
                    # every utterance slot of the demonstration repeats the same (state, window) pairs
                    src.append(np.tile(a, len(ids)))
                    dst.append(np.tile(b, len(ids)))
                    nrow.append(np.tile(a + r * m, len(ids)))
                    utt.append(np.repeat(ids, len(a)))
        offset += t
    cat = lambda parts: torch.from_numpy(np.concatenate(parts))  # noqa: E731
    utt_t = cat(utt)
    order = torch.argsort(utt_t, stable=True)
    counts = torch.bincount(utt_t, minlength=len(bank.utterances)).tolist()
    bounds, start = {}, 0
    for u, c in enumerate(counts):
        if c:
            bounds[u] = (start, start + c)
        start += c
    return Samples(clean=torch.from_numpy(clean), noise=torch.from_numpy(noise), src=cat(src), noise_row=cat(nrow),
                   dst=cat(dst), utt=utt_t, order=order, bounds=bounds,
                   tool=None if kinematics is None else ToolPath.of(clean, kinematics),
                   hand=_hand_column(demos) if hand else None)


def _hand_column(demos: list[Demo]) -> torch.Tensor:
    """The hand's state at every row of the demonstrations, 1 closed and −1 open (the gripper's toggles)."""
    closed = np.concatenate([gripper_closed(d.gripper, len(d.q)) for d in demos])
    return torch.from_numpy((closed * 2.0 - 1.0).astype(np.float32))


def epoch_groups(samples: Samples, group_size: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """Shuffle each utterance's samples, cut them into groups, shuffle the groups: (G×g indices, G utterances).

    Grouping by utterance is what lets FiLM run once per utterance; mixing many groups per batch keeps each
    gradient step multi-task. Up to group_size − 1 samples per utterance sit out an epoch (a different few
    each epoch).
    """
    groups, owners = [], []
    for u, (lo, hi) in samples.bounds.items():
        n = (hi - lo) // group_size
        if n == 0:
            continue
        perm = samples.order[lo + torch.randperm(hi - lo, generator=generator)[: n * group_size]]
        groups.append(perm.view(n, group_size))
        owners.append(torch.full((n,), u, dtype=torch.long))
    g, o = torch.cat(groups), torch.cat(owners)
    shuffle = torch.randperm(len(g), generator=generator)
    return g[shuffle], o[shuffle]
