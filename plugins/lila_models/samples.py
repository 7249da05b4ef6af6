"""The augmented training set as index tensors, built with numpy in one pass (never one call per sample).

A sample is (state row, window w, noise draw, utterance): its input is the noisy state q[i] + ε, its target the
recomputed action q[i + w] − (q[i] + ε) (and, with ``reverse``, q[i] − (q[i + w] + ε)). Each demonstration's noise
(σ = 0.01 by default) is drawn once per
augmentation round and shared by its windows and utterances, as in the original pipeline.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from lila_core.bank import ExemplarBank
from lila_core.datasets import Demo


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

    def __len__(self) -> int:
        return int(self.src.shape[0])

    def states(self, idx: torch.Tensor) -> torch.Tensor:
        return self.clean[self.src[idx]] + self.noise[self.noise_row[idx]]

    def actions(self, idx: torch.Tensor, noisy: torch.Tensor) -> torch.Tensor:
        return self.clean[self.dst[idx]] - noisy


def build_samples(demos: list[Demo], bank: ExemplarBank, windows: int, rounds: int, noise_std: float,
                  seed: int, reverse: bool = False) -> Samples:
    """``reverse`` adds each window run backwards, q[i + w] + ε to q[i]: joint motion undone is motion too, so
    the latent space gains the way back along every demonstration (one input's opposite then undoes it)."""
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
                   dst=cat(dst), utt=utt_t, order=order, bounds=bounds)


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
