"""Algorithm 1 of the paper's appendix: score crowd workers by how far their utterances sit from each task's
mean embedding (cosine distance, averaged over the tasks they annotated) and keep the least noisy."""
from __future__ import annotations

from collections import defaultdict

import numpy as np

from lila_core import LilaError
from lila_core.annotations import Annotation


def worker_scores(rows: list[Annotation], embeddings: np.ndarray) -> dict[str, float]:
    """Mean over tasks of the cosine distance between a worker's utterance and that task's mean embedding."""
    if len(rows) != len(embeddings):
        raise LilaError("one embedding per annotation is needed")
    by_task: dict[str, list[int]] = defaultdict(list)
    for i, r in enumerate(rows):
        by_task[r.task].append(i)
    distances: dict[str, list[float]] = defaultdict(list)
    for idx in by_task.values():
        mean = embeddings[idx].mean(axis=0)
        mean = mean / max(float(np.linalg.norm(mean)), 1e-12)
        for i in idx:
            e = embeddings[i] / max(float(np.linalg.norm(embeddings[i])), 1e-12)
            distances[rows[i].worker].append(1.0 - float(e @ mean))
    return {w: float(np.mean(d)) for w, d in distances.items()}


def select_workers(scores: dict[str, float], keep: int) -> tuple[list[str], list[str]]:
    """(kept, removed): the ``keep`` workers with the lowest scores are kept; ties broken by name."""
    if keep < 0:
        raise LilaError("--keep-workers must be ≥ 0")
    ranked = sorted(scores, key=lambda w: (scores[w], w))
    return ranked[:keep], sorted(ranked[keep:])
