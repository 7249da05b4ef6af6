"""The ``sbert`` grounding: embed the utterance, retrieve the nearest training exemplar, refuse if too far.

Going beyond the paper, which maps every utterance to some exemplar: below ``min_similarity`` the utterance is
refused (``accepted = False``) and the robot stays still until the person rephrases.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from lila_core import ConfigError, Grounded, Grounding
from lila_core.bank import ExemplarBank

from .bankio import load_bank
from .embedder import canonical, get_embedder


class SbertConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    model: str = Field("default", description="sentence-transformers model: 'default' (embedded "
                                               "all-MiniLM-L6-v2), a model name or a local folder")
    bank: Path | None = Field(None, description="exemplar bank: a model folder or a dataset folder; "
                                                "default: the controller's model folder")
    min_similarity: float = Field(0.4, ge=-1, le=1, description="cosine similarity below which an utterance "
                                                                 "is refused")
    top_k: int = Field(3, ge=1, le=50, description="alternatives reported with each result")


class SbertGrounding(Grounding):
    """Without a bank it still embeds (``lila train`` builds banks with it); grounding then needs one."""

    def __init__(self, config: SbertConfig, bank: ExemplarBank | None = None):
        self.config = config
        if bank is None and config.bank is not None:
            bank = load_bank(config.bank, config.model)
        model = canonical(config.model)
        if bank is not None and config.model == "default":
            model = bank.embedding_model
        if bank is not None and model != bank.embedding_model:
            raise ConfigError(f"grounding.model: {model!r} differs from the model the bank was embedded with "
                              f"({bank.embedding_model!r})")
        self.bank = bank
        self.embedder = get_embedder(model)
        self.embedding_model = self.embedder.name

    def embed(self, texts: list[str]) -> np.ndarray:
        return self.embedder.embed(list(texts))

    def _result(self, utterance: str, embedding: np.ndarray) -> Grounded:
        if not utterance.strip() or not np.all(np.isfinite(embedding)):
            return Grounded(utterance, None, None, None, 0.0, False)
        bank = self.bank
        assert bank is not None  # ground_many() has checked it
        hits = bank.nearest(embedding, self.config.top_k)
        best, sim = hits[0]
        alternatives = tuple((bank.utterances[i], bank.tasks[i], s) for i, s in hits)
        exemplar = bank.utterances[best]
        return Grounded(utterance=utterance, exemplar=exemplar, embedding=bank.embeddings[best],
                        task=bank.tasks[best], similarity=sim, accepted=sim >= self.config.min_similarity,
                        alternatives=alternatives)

    def ground_many(self, utterances: list[str]) -> list[Grounded]:
        if self.bank is None:
            raise ConfigError("grounding.bank: no exemplar bank; give a model folder (or set controller.model)")
        embeddings = self.embedder.embed(list(utterances))
        return [self._result(u, e) for u, e in zip(utterances, embeddings)]

    def ground(self, utterance: str) -> Grounded:
        return self.ground_many([utterance])[0]
