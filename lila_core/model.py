"""Latent-action models: decoders from a low-dimensional input (and language) to joint velocities."""
from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np


class LatentActionModel(ABC):
    """A decoder ``(state, z, embedding) -> action``; batched, numpy in and out."""

    state_dim: int
    latent_dim: int
    conditioned: bool  # whether the decoder reads the language embedding

    @abstractmethod
    def decode(self, state: np.ndarray, z: np.ndarray, embedding: np.ndarray | None) -> np.ndarray:
        """Actions (B×state_dim) for states (B×state_dim), latents (B×latent_dim), embeddings (B×E) or None."""
