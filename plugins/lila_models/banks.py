"""A dataset's exemplar bank for training: its utterances embedded by a grounding plugin, composed through the
registry (``--grounding``, default sbert), never imported."""
from __future__ import annotations

from lila_core import ConfigError
from lila_core.bank import ExemplarBank, embed_pairs
from lila_core.datasets import Dataset
from lila_core.setups import build_component


def embedding_grounding(grounding: str, embedding_model: str):  # type: ignore[no-untyped-def]
    """A grounding plugin that embeds utterances (composed through the registry, never imported)."""
    return build_component("groundings", {"type": grounding, "model": embedding_model}, "--grounding")


def dataset_bank(dataset: Dataset, grounding, embedding_model: str = "default") -> ExemplarBank:  # type: ignore[no-untyped-def]
    """The dataset's utterances embedded by ``grounding`` (a built grounding, or a grounding plugin's name)."""
    g = embedding_grounding(grounding, embedding_model) if isinstance(grounding, str) else grounding
    try:
        return embed_pairs(dataset.utterance_pairs(), g.embed, g.embedding_model or embedding_model)
    except NotImplementedError as exc:
        raise ConfigError(f"--grounding: {exc}") from None
