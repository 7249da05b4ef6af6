"""A trained model at control time: joint velocities from (q, joystick axes, exemplar embedding)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from lila_core import LatentActionModel, LilaError

from .folder import LoadedModel


class TrainedModel(LatentActionModel):
    """Decodes Δq over the training windows and converts it to rad/s with the data rate.

    A decoded Δq spans on average (1 + W) / 2 data steps (windows 1..W), so velocity = Δq · data_hz · 2 / (1 + W).
    FiLM parameters depend only on the exemplar, so they are computed once per instruction and cached.
    """

    def __init__(self, loaded: LoadedModel):
        self.loaded = loaded
        self.arch = loaded.arch
        self.state_dim, self.latent_dim = loaded.state_dim, loaded.latent_dim
        self.conditioned = loaded.arch in ("lila", "imitation")
        self.latent_scale = loaded.latent_scale
        self.to_velocity = loaded.data_hz * 2.0 / (1.0 + loaded.windows)
        self._mean = torch.from_numpy(loaded.state_mean)
        self._std = torch.from_numpy(loaded.state_std)
        self._film_key: bytes | None = None
        self._film = None

    @classmethod
    def from_folder(cls, folder: Path, arch: str | None = None) -> "TrainedModel":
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
            self._film = net.films(t) if self.arch != "imitation" else (net.film(t), None)
            self._film_key = key
        return self._film

    @torch.no_grad()
    def decode(self, state: np.ndarray, z: np.ndarray, embedding: np.ndarray | None) -> np.ndarray:
        """Δq (B×n) for states (B×n) and latents (B×d); one embedding (E) for all rows, or one per row (B×E)."""
        s = (torch.as_tensor(np.atleast_2d(state), dtype=torch.float32) - self._mean) / self._std
        emb = None if embedding is None else np.atleast_2d(embedding)
        films = self._films(emb)
        # FiLM parameters broadcast over the second axis: (1, B, ·) for one embedding, (B, 1, ·) for one per row
        grouped = emb is not None and emb.shape[0] > 1
        s3 = s.unsqueeze(1) if grouped else s.unsqueeze(0)
        net = self.loaded.net
        if self.arch == "imitation":
            out = net.act(s3, films[0])
        else:
            zt = torch.as_tensor(np.atleast_2d(z), dtype=torch.float32)
            z3 = zt.unsqueeze(1) if grouped else zt.unsqueeze(0)
            out = net.decode(s3, z3, None if films is None else films[1])
        return out.reshape(s.shape[0], -1).numpy()

    def velocities(self, q: np.ndarray, axes: np.ndarray, embedding: np.ndarray | None) -> np.ndarray:
        """rad/s (B×n) at one state for B inputs (B×k axes in [-1, 1], scaled to the latent range of training)."""
        axes = np.atleast_2d(np.asarray(axes, dtype=np.float32))
        z = np.zeros((axes.shape[0], self.latent_dim), dtype=np.float32)
        k = min(axes.shape[1], self.latent_dim)
        z[:, :k] = axes[:, :k] * self.latent_scale[:k]
        states = np.repeat(np.asarray(q, dtype=np.float32)[None], axes.shape[0], axis=0)
        return self.decode(states, z, embedding).astype(np.float64) * self.to_velocity

    def velocity(self, q: np.ndarray, axes: np.ndarray, embedding: np.ndarray | None) -> np.ndarray:
        """rad/s for one state and one input."""
        return self.velocities(q, np.asarray(axes).reshape(1, -1), embedding)[0]
