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
    #: why it was refused before any retrieval: a question, a negated request, STOP (see ``lila_core.speech``)
    reason: str | None = None
    #: what kind of text it was: "request", "question", "negated" or "stop"
    kind: str = "request"


class Grounding(ABC):
    """Maps free text to the nearest exemplar of a bank of training utterances."""

    #: the sentence-embedding model's name, recorded in the banks it embeds (``embed`` below)
    embedding_model: str | None = None

    @abstractmethod
    def ground(self, utterance: str) -> Grounded:
        """Ground one utterance; may take tens of milliseconds, so the loop runs it in the background."""

    def ground_many(self, utterances: list[str]) -> list[Grounded]:
        """Ground a batch; implementations override this to embed in one pass."""
        return [self.ground(u) for u in utterances]

    def understand(self, utterance: str) -> Grounded:
        """What the session calls: :meth:`ground`, after screening out questions, negated requests and STOP
        (which a sentence embedding cannot tell from requests; see :func:`lila_core.speech.screen`)."""
        return self.understand_many([utterance])[0]

    def understand_many(self, utterances: list[str]) -> list[Grounded]:
        """:meth:`understand` for a batch, the requests grounded in one :meth:`ground_many` call."""
        from .speech import screen

        screened = [screen(u) for u in utterances]
        requests = [u for u, s in zip(utterances, screened) if s.kind == "request"]
        grounded = iter(self.ground_many(requests) if requests else [])
        return [next(grounded) if s.kind == "request" else
                Grounded(u, None, None, None, 0.0, False, reason=s.reason, kind=s.kind)
                for u, s in zip(utterances, screened)]

    def embed(self, texts: list[str]) -> np.ndarray:
        """Unit-norm sentence embeddings, one row per text: ``lila train`` embeds a dataset's utterances into
        a model's exemplar bank with it. Optional; a grounding that cannot embed raises NotImplementedError."""
        raise NotImplementedError(f"{type(self).__name__} cannot embed texts")
