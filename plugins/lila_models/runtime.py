"""The built-in architectures at control time, behind ``lila_core.LatentActionModel``.

``decode`` takes latents in [-1, 1], scales them to the range the encoder produced in training, decodes Δq over
the training windows and converts it to rad/s (a tool-space decoder, ``nets.TOOL``: the tool's motion over the
windows, to a twist in m/s and rad/s). FiLM parameters depend only on the exemplar, so they are computed
once per instruction and cached.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import numpy as np
import torch

from lila_core import LatentActionModel, LilaError
from lila_core.bank import ExemplarBank

from .folder import LoadedModel
from .nets import CONDITIONED, ImitationPolicy, LatentAutoencoder
from .stick import ANY, StickMap


class TrainedModel(LatentActionModel):
    def __init__(self, loaded: LoadedModel):
        # decoding is a few tiny matrix products: threads only add contention (badly so beside other processes)
        torch.set_num_threads(1)
        self.loaded, self.fields = loaded, loaded.fields
        self.arch = loaded.arch
        self.state_dim, self.latent_dim = self.fields.state_dim, self.fields.latent_dim
        self.conditioned = loaded.arch in CONDITIONED
        self.action = "tool_twist" if loaded.tool_std is not None else "joint_velocity"
        self.bank: ExemplarBank = self.fields.bank
        self.joint_range = self.fields.joint_range
        self.reads_hand = loaded.hand
        self._film_key: bytes | None = None
        self._film: tuple[Any, Any] | None = None
        stick = self.fields.meta.get("stick_map")
        self.stick = StickMap(stick) if stick is not None and self.latent_dim == 2 else None

    @classmethod
    def from_folder(cls, folder: Path, arch: str | None = None) -> TrainedModel:
        loaded = LoadedModel(folder)
        if arch is not None and loaded.arch != arch:
            raise LilaError(f"{folder}: a {loaded.arch!r} model, not {arch!r}")
        return cls(loaded)

    def _films(self, embedding: np.ndarray | None):  # type: ignore[no-untyped-def]
        if not self.conditioned:
            return None
        if embedding is None:
            raise LilaError(f"a {self.arch} model needs an instruction's embedding")
        e = np.asarray(embedding, dtype=np.float32)
        key = e.tobytes()
        if key != self._film_key:
            t = torch.from_numpy(e).reshape(-1, e.shape[-1])
            net = self.loaded.net
            # the net is the arch's (nets.build): an imitation policy, else a latent autoencoder
            self._film = (cast(LatentAutoencoder, net).films(t) if self.arch != "imitation"
                          else (cast(ImitationPolicy, net).film(t), None))
            self._film_key = key
        return self._film

    def _latents(self, z: np.ndarray, embedding: np.ndarray | None) -> np.ndarray:
        """Stick rows to the decoder's latents: the folder's stick map for each row's task (the bank's exemplar
        nearest the embedding; the pooled entry for a model without language), else ``latent_scale``."""
        if self.stick is None:
            return self.fields.latents(z)
        z = np.atleast_2d(np.asarray(z, dtype=np.float32))
        if not self.conditioned:
            tasks = [ANY] * len(z)
        elif embedding is None:
            raise LilaError(f"a {self.arch} model needs an instruction's embedding")
        else:
            nearest = np.argmax(np.atleast_2d(embedding) @ self.bank.embeddings.T, axis=1)
            tasks = [self.bank.tasks[i] for i in nearest]
            tasks = tasks * len(z) if len(tasks) == 1 else tasks
        return self.stick.latents(z, tasks)

    def decode(self, state: np.ndarray, z: np.ndarray, embedding: np.ndarray | None,
               hand: np.ndarray | None = None) -> np.ndarray:
        if self.action != "joint_velocity":
            raise LilaError(f"{self.loaded.folder}: a {self.arch} model decodes the tool's motion (decode_twist), "
                            "not joint velocities")
        return self._decoded(state, z, embedding, hand)

    def decode_twist(self, state: np.ndarray, z: np.ndarray, embedding: np.ndarray | None,
                     hand: np.ndarray | None = None) -> np.ndarray:
        if self.action != "tool_twist":
            raise LilaError(f"{self.loaded.folder}: a {self.arch} model decodes joint velocities, not the tool's "
                            "motion")
        return self._decoded(state, z, embedding, hand)

    def _inputs(self, state: np.ndarray, hand: np.ndarray | None) -> torch.Tensor:
        """The network's state input: the normalised joints, and for a model that reads the hand its state
        (training's 1 closed, −1 open) as the last column."""
        s = self.fields.normalise(state)
        if not self.reads_hand:
            return torch.from_numpy(s)
        if hand is None:
            raise LilaError(f"{self.loaded.folder}: this model reads the hand's state; decode needs hand")
        closed = np.asarray(hand, dtype=np.float32).reshape(-1, 1)
        if len(closed) != len(s):
            raise LilaError(f"hand: {len(closed)} flags for {len(s)} states (one per state)")
        return torch.from_numpy(np.concatenate([s, closed * 2.0 - 1.0], 1))

    @torch.no_grad()
    def _decoded(self, state: np.ndarray, z: np.ndarray, embedding: np.ndarray | None,
                 hand: np.ndarray | None) -> np.ndarray:
        s = self._inputs(state, hand)
        emb = None if embedding is None else np.atleast_2d(embedding)
        films = self._films(emb)
        # FiLM parameters broadcast over the second axis: (1, B, ·) for one embedding, (B, 1, ·) for one per row
        grouped = emb is not None and emb.shape[0] > 1
        s3 = s.unsqueeze(1) if grouped else s.unsqueeze(0)
        net = self.loaded.net
        if self.arch == "imitation":
            out = cast(ImitationPolicy, net).act(s3, films[0])
        else:
            zt = torch.from_numpy(self._latents(z, emb))
            z3 = zt.unsqueeze(1) if grouped else zt.unsqueeze(0)
            out = cast(LatentAutoencoder, net).decode(s3, z3, None if films is None else films[1])
        decoded = out.reshape(s.shape[0], -1).numpy()
        return self.fields.velocity(decoded if self.loaded.tool_std is None else decoded * self.loaded.tool_std)
