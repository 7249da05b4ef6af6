"""Where the sbert grounding's exemplar bank comes from: a model folder's model.json, or a dataset's utterances
embedded now."""
from __future__ import annotations

from pathlib import Path

from lila_core import LilaError
from lila_core.bank import ExemplarBank, embed_pairs
from lila_core.datasets import Dataset
from lila_core.modelfolder import load_bank as model_bank

from .embedder import get_embedder


def bank_from_dataset(dataset: Dataset, embedding_model: str = "default") -> ExemplarBank:
    """Every distinct (utterance, task) of a dataset, embedded in one batch."""
    embedder = get_embedder(embedding_model)
    return embed_pairs(dataset.utterance_pairs(), embedder.embed, embedder.name)


def load_bank(source: Path, embedding_model: str = "default") -> ExemplarBank:
    """A model folder (model.json with a bank) or a dataset folder (index.json)."""
    source = Path(source)
    model_json = source / "model.json" if source.is_dir() else source
    if model_json.is_file() and model_json.suffix == ".json" and model_json.name != "index.json":
        return model_bank(model_json)
    if (source / "index.json").is_file():
        return bank_from_dataset(Dataset.load(source), embedding_model)
    raise LilaError(f"{source}: neither a model folder (model.json) nor a dataset folder (index.json)")
