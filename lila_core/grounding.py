"""Language grounding: an utterance becomes a known task through a sentence embedding and retrieval."""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Grounded:
    """The result of grounding one utterance; ``accepted`` is False when nothing known is close enough."""

    utterance: str
    exemplar: str | None
    embedding: np.ndarray | None
    task: str | None
    similarity: float
    accepted: bool
    alternatives: tuple[tuple[str, str, float], ...] = ()  # (exemplar, task, similarity), best first


class Grounding(ABC):
    """Maps free text to the nearest exemplar of a bank of training utterances."""

    @abstractmethod
    def ground(self, utterance: str) -> Grounded:
        """Ground one utterance; may take tens of milliseconds, so the loop runs it in the background."""

    def ground_many(self, utterances: list[str]) -> list[Grounded]:
        """Ground a batch; implementations override this to embed in one pass."""
        return [self.ground(u) for u in utterances]
