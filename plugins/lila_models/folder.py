"""Model folders: ``model.safetensors`` (weights only, never pickle) + ``model.json`` (everything else).

``model.json`` holds the architecture and its dimensions, the embedding model, state normalisation, the latent
scale, the data rate, the exemplar bank and the training metrics. Loading checks every field and every tensor
shape, so a corrupt or mismatched folder fails with a message that names the problem.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from lila_core import LilaError
from lila_core.bank import ExemplarBank
from lila_core.jsonfile import read_object

from .nets import ARCHS, build
from .train import Trained

FORMAT = "lila-model/1"
REQUIRED = ("format", "arch", "state_dim", "latent_dim", "hidden_dim", "embedding_dim", "state_mean",
            "state_std", "latent_scale", "data_hz", "windows", "bank")


def save(trained: Trained, bank: ExemplarBank, data_hz: float, folder: Path, tasks: list[str]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    net, r = trained.net, trained.recipe
    tensors = {k: v.detach().contiguous() for k, v in net.state_dict().items()}
    save_file(tensors, str(folder / "model.safetensors"))
    meta = {
        "format": FORMAT, "arch": r.arch, "state_dim": net.state_dim, "latent_dim": net.latent_dim,
        "hidden_dim": r.hidden, "embedding_dim": bank.dim, "embedding_model": bank.embedding_model,
        "state_mean": trained.state_mean.tolist(), "state_std": trained.state_std.tolist(),
        "latent_scale": np.asarray(trained.latent_scale).tolist(), "data_hz": data_hz,
        "windows": r.effective_windows(), "action": "delta_q", "tasks": tasks,
        "recipe": {k: v for k, v in vars(r).items()},
        "metrics": {k: v for k, v in trained.metrics.items() if k != "history"},
        "history": trained.metrics.get("history", []),
        "bank": bank.to_json(),
    }
    (folder / "model.json").write_text(json.dumps(meta, indent=1) + "\n")
    return folder


class LoadedModel:
    """A model folder read back: the network (eval mode), its metadata, and its exemplar bank."""

    def __init__(self, folder: Path):
        folder = Path(folder)
        meta_path, weights_path = folder / "model.json", folder / "model.safetensors"
        if not meta_path.is_file() or not weights_path.is_file():
            raise LilaError(f"{folder}: not a model folder (needs model.json and model.safetensors); "
                            f"train one with `lila train`")
        meta = read_object(meta_path)
        missing = [k for k in REQUIRED if k not in meta]
        if missing:
            raise LilaError(f"{meta_path}: missing field(s) {', '.join(missing)}")
        if meta["format"] != FORMAT:
            raise LilaError(f"{meta_path}: format {meta['format']!r}, expected {FORMAT!r}")
        if meta["arch"] not in ARCHS:
            raise LilaError(f"{meta_path}: unknown arch {meta['arch']!r}; expected one of {', '.join(ARCHS)}")
        try:
            dims = {k: int(meta[k]) for k in ("state_dim", "latent_dim", "hidden_dim", "embedding_dim")}
            self.state_mean = np.asarray(meta["state_mean"], dtype=np.float32).reshape(dims["state_dim"])
            self.state_std = np.asarray(meta["state_std"], dtype=np.float32).reshape(dims["state_dim"])
            self.latent_scale = np.asarray(meta["latent_scale"], dtype=np.float32).reshape(-1)
            self.data_hz = float(meta["data_hz"])
            self.windows = int(meta["windows"])
        except (TypeError, ValueError) as exc:
            raise LilaError(f"{meta_path}: malformed field: {exc}") from None
        if not (np.all(np.isfinite(self.state_mean)) and np.all(self.state_std > 0) and self.data_hz > 0):
            raise LilaError(f"{meta_path}: normalisation or data_hz out of range")
        self.bank = ExemplarBank.from_json(meta["bank"])
        if self.bank.dim != dims["embedding_dim"]:
            raise LilaError(f"{meta_path}: bank embeddings have {self.bank.dim} dimensions, the model "
                            f"{dims['embedding_dim']}")
        self.meta, self.arch = meta, meta["arch"]
        self.state_dim, self.latent_dim = dims["state_dim"], dims["latent_dim"]
        self.net = build(self.arch, self.state_dim, self.latent_dim, dims["hidden_dim"], dims["embedding_dim"])
        try:
            tensors = load_file(str(weights_path))
        except (SafetensorError, OSError, ValueError) as exc:
            raise LilaError(f"{weights_path}: corrupt weights file ({exc})") from None
        expected = self.net.state_dict()
        problems = [k for k in expected if k not in tensors or tensors[k].shape != expected[k].shape]
        extra = [k for k in tensors if k not in expected]
        if problems or extra:
            raise LilaError(f"{weights_path}: does not match a {self.arch} model of model.json's dimensions "
                            f"(mismatched: {', '.join((problems + extra)[:4])})")
        if not all(torch.isfinite(t).all() for t in tensors.values()):
            raise LilaError(f"{weights_path}: non-finite weights")
        self.net.load_state_dict(tensors)
        self.net.eval()
        self.folder = folder


def load(folder: Path) -> LoadedModel:
    return LoadedModel(folder)
