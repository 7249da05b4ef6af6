"""The exemplar bank: training utterances with their task labels and unit-norm embeddings, searched exactly."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import LilaError


@dataclass
class ExemplarBank:
    utterances: list[str]
    tasks: list[str]
    embeddings: np.ndarray  # U×E, unit norm
    embedding_model: str

    def __post_init__(self) -> None:
        e = np.asarray(self.embeddings, dtype=np.float32)
        if e.ndim != 2 or e.shape[0] != len(self.utterances) or len(self.tasks) != len(self.utterances):
            raise LilaError(f"exemplar bank: {len(self.utterances)} utterances, {len(self.tasks)} tasks and "
                            f"embeddings of shape {e.shape} do not match")
        if not np.all(np.isfinite(e)):
            raise LilaError("exemplar bank: non-finite embeddings")
        norms = np.linalg.norm(e, axis=1, keepdims=True)
        self.embeddings = e / np.maximum(norms, 1e-12)

    @property
    def dim(self) -> int:
        return int(self.embeddings.shape[1])

    def nearest(self, query: np.ndarray, k: int = 1) -> list[tuple[int, float]]:
        """Indices and cosine similarities of the k nearest exemplars, best first (exact search)."""
        q = np.asarray(query, dtype=np.float32).reshape(-1)
        if q.shape[0] != self.dim:
            raise LilaError(f"query embedding has {q.shape[0]} dimensions, the bank {self.dim}")
        q = q / max(float(np.linalg.norm(q)), 1e-12)
        sims = self.embeddings @ q
        order = np.argsort(-sims, kind="stable")[:k]
        return [(int(i), float(sims[i])) for i in order]

    def to_json(self) -> dict[str, Any]:
        return {"embedding_model": self.embedding_model, "utterances": self.utterances, "tasks": self.tasks,
                "embeddings": [[round(float(x), 7) for x in row] for row in self.embeddings]}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> ExemplarBank:
        try:
            return cls(utterances=list(data["utterances"]), tasks=list(data["tasks"]),
                       embeddings=np.asarray(data["embeddings"], dtype=np.float32),
                       embedding_model=str(data["embedding_model"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise LilaError(f"exemplar bank: missing or malformed field ({exc})") from None


def embed_pairs(pairs: list[tuple[str, str]], embed: Callable[[list[str]], np.ndarray],
                embedding_model: str) -> ExemplarBank:
    """A bank of (utterance, task) pairs, embedded in one batch by ``embed`` (a grounding's)."""
    pairs = sorted(set(pairs))
    if not pairs:
        raise LilaError("no utterances to build an exemplar bank from")
    return ExemplarBank(utterances=[u for u, _ in pairs], tasks=[t for _, t in pairs],
                        embeddings=embed([u for u, _ in pairs]), embedding_model=embedding_model)
