"""Where an exemplar bank comes from: a model folder's model.json, or a dataset's utterances embedded now."""
from __future__ import annotations

from pathlib import Path

from lila_core import LilaError
from lila_core.bank import ExemplarBank
from lila_core.datasets import Dataset
from lila_core.jsonfile import read_object

from .embedder import get_embedder


def bank_from_dataset(dataset: Dataset, embedding_model: str = "default") -> ExemplarBank:
    """Every distinct (utterance, task) of a dataset, embedded in one batch."""
    pairs = sorted({(u, d.task) for d in dataset.demos for u in d.utterances})
    if not pairs:
        raise LilaError("the dataset has no utterances to build an exemplar bank from")
    embedder = get_embedder(embedding_model)
    return ExemplarBank(utterances=[u for u, _ in pairs], tasks=[t for _, t in pairs],
                        embeddings=embedder.embed([u for u, _ in pairs]), embedding_model=embedder.name)


def load_bank(source: Path, embedding_model: str = "default") -> ExemplarBank:
    """A model folder (model.json with a bank) or a dataset folder (index.json)."""
    source = Path(source)
    model_json = source / "model.json" if source.is_dir() else source
    if model_json.is_file() and model_json.suffix == ".json" and model_json.name != "index.json":
        data = read_object(model_json)
        if "bank" not in data:
            raise LilaError(f"{model_json}: no exemplar bank ('bank' field)")
        return ExemplarBank.from_json(data["bank"])
    if (source / "index.json").is_file():
        return bank_from_dataset(Dataset.load(source), embedding_model)
    raise LilaError(f"{source}: neither a model folder (model.json) nor a dataset folder (index.json)")
