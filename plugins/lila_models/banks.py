"""A dataset's exemplar bank for training: its utterances embedded by a grounding plugin, composed through the
registry (``--grounding``; by default the one installed, found as a third party's would be), never imported."""
from __future__ import annotations

from lila_core import ConfigError
from lila_core.bank import ExemplarBank, embed_pairs
from lila_core.datasets import Dataset
from lila_core.plugins import registry
from lila_core.setups import build_component, only_grounding


def embedding_grounding(grounding: str | None, embedding_model: str):  # type: ignore[no-untyped-def]
    """A grounding plugin that embeds utterances (composed through the registry, never imported); None: the one
    installed."""
    if grounding is None:
        grounding = only_grounding(registry())
        if grounding is None:
            names = registry().names("groundings")
            raise ConfigError(f"--grounding: give one of {', '.join(names)}" if names else
                              "--grounding: no grounding plugin is installed to embed the utterances")
    return build_component("groundings", {"type": grounding, "model": embedding_model}, "--grounding")


def dataset_bank(dataset: Dataset, grounding, embedding_model: str = "default") -> ExemplarBank:  # type: ignore[no-untyped-def]
    """The dataset's utterances embedded by ``grounding`` (a built grounding, a grounding plugin's name, or None:
    the one installed)."""
    built = grounding is not None and not isinstance(grounding, str)
    g = grounding if built else embedding_grounding(grounding, embedding_model)
    try:
        return embed_pairs(dataset.utterance_pairs(), g.embed, g.embedding_model or embedding_model)
    except NotImplementedError as exc:
        raise ConfigError(f"--grounding: {exc}") from None
