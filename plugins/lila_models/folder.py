"""The built-in architectures' model folders: ``lila train``'s fields (``lila_core.modelfolder``) plus the recipe
and metrics, written from a trained network and read back into one with every tensor shape checked."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from lila_core import LilaError
from lila_core.bank import ExemplarBank
from lila_core.modelfolder import TrainedFolder, write

from .nets import ARCHS, TOOL, TOOL_DIM, build


def save(trained, bank: ExemplarBank, data_hz: float, folder: Path, tasks: list[str],  # type: ignore[no-untyped-def]
         joint_range: tuple[list[float], list[float]] | None = None) -> Path:
    """Write a trained network (any architecture's ``torch.nn.Module``) as a model folder; ``joint_range``: the
    limits of the arm its data was recorded on, when known."""
    net, r = trained.net, trained.recipe
    tensors = {k: v.detach().cpu().contiguous().numpy() for k, v in net.state_dict().items()}
    meta = {
        "arch": r.arch, "state_dim": trained.state_dim, "latent_dim": r.latent_dim if trained.latent_scale.size else 0,
        "hidden_dim": r.hidden, "embedding_dim": bank.dim, "embedding_model": bank.embedding_model,
        "state_mean": trained.state_mean.tolist(), "state_std": trained.state_std.tolist(),
        "latent_scale": np.asarray(trained.latent_scale).tolist(), "data_hz": data_hz,
        "windows": r.effective_windows(), "action": "delta_q" if trained.tool_std is None else "delta_tool",
        "tasks": tasks,
        "recipe": dict(vars(r)),
        "metrics": {k: v for k, v in trained.metrics.items() if k != "history"},
        "history": trained.metrics.get("history", []),
        "bank": bank.to_json(),
    }
    for name in ("latent_support", "stick_map", "stick_coverage"):
        if getattr(trained, name) is not None:
            meta[name] = getattr(trained, name)
    if r.hand:
        meta["hand"] = True
    if trained.tool_std is not None:
        meta["tool_std"] = np.asarray(trained.tool_std).tolist()
    if joint_range is not None:
        meta["joint_range"] = {"q_min": list(joint_range[0]), "q_max": list(joint_range[1])}
    return write(folder, tensors, meta)


class LoadedModel:
    """A built-in architecture's folder read back: the network (eval mode) and the folder's fields."""

    def __init__(self, folder: Path):
        self.fields = f = TrainedFolder.read(folder)
        if f.arch not in ARCHS:
            raise LilaError(f"{folder}/model.json: arch {f.arch!r} is not a built-in ({', '.join(ARCHS)})")
        self.arch, self.folder = f.arch, Path(folder)
        #: whether the decoder reads the hand's state (``lila train --hand``)
        self.hand = f.meta.get("hand", False)
        if not isinstance(self.hand, bool):
            raise LilaError(f"{folder}/model.json: hand must be true or false, not {self.hand!r}")
        if self.hand and f.arch == "imitation":
            raise LilaError(f"{folder}/model.json: hand is true, but a policy (imitation) reads no hand's state")
        self.net = build(f.arch, f.state_dim, f.latent_dim, f.hidden_dim, f.embedding_dim, self.hand)
        expected = self.net.state_dict()
        problems = [k for k in expected if k not in f.tensors or tuple(f.tensors[k].shape) != tuple(expected[k].shape)]
        extra = [k for k in f.tensors if k not in expected]
        if problems or extra:
            raise LilaError(f"{folder}/model.safetensors: does not match a {f.arch} model of model.json's "
                            f"dimensions (mismatched: {', '.join((problems + extra)[:4])})")
        self.net.load_state_dict({k: torch.from_numpy(v) for k, v in f.tensors.items()})
        self.net.eval()
        #: a tool-space decoder's per-axis scale of its output (``Trainer.tool_std``), else None
        self.tool_std: np.ndarray | None = None
        if f.arch in TOOL:
            try:
                self.tool_std = np.asarray(f.meta["tool_std"], dtype=np.float64).reshape(TOOL_DIM)
            except (KeyError, TypeError, ValueError):
                raise LilaError(f"{folder}/model.json: a {f.arch} model needs tool_std, {TOOL_DIM} numbers") from None
            if not np.all(np.isfinite(self.tool_std) & (self.tool_std > 0)):
                raise LilaError(f"{folder}/model.json: tool_std must be positive and finite")
