"""Latent-action models: decoders from a low-dimensional input (and language) to joint velocities.

A decoder is a plugin like any other: ``register_models`` maps an architecture name (a model folder's
``model.json`` ``arch``) to a factory, and the latent-action controllers drive every registered architecture
through :class:`LatentActionModel` alone.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .bank import ExemplarBank
from .errors import LilaError


class LatentActionModel(ABC):
    """A decoder ``(state, z, embedding) -> joint velocities (rad/s)``, and for one that ``reads_hand`` the hand's
    state too; batched, numpy in and out."""

    #: what the model decodes: ``"joint_velocity"`` (``decode``), or ``"tool_twist"`` (``decode_twist``: the tool's
    #: motion, for a controller that solves the arm's kinematics; its ``decode`` raises ``LilaError``)
    action: str = "joint_velocity"
    state_dim: int
    latent_dim: int  # 0 for a policy that reads no latent input (imitation)
    conditioned: bool  # whether the decoder reads the language embedding
    #: the exemplars the model was trained with, for grounding instructions against; None if it carries none
    bank: ExemplarBank | None = None
    #: the joint limits (q_min, q_max) of the arm its training data was recorded on, or None when unknown: a
    #: controller refuses the model on an arm with other limits (its motions were learned inside those)
    joint_range: tuple[list[float], list[float]] | None = None
    #: whether the decoder also reads the hand's state: a controller then passes ``hand`` to ``decode`` (and
    #: ``decode_twist``), and never to a model that leaves this False
    reads_hand: bool = False

    @abstractmethod
    def decode(self, state: np.ndarray, z: np.ndarray, embedding: np.ndarray | None,
               hand: np.ndarray | None = None) -> np.ndarray:
        """Joint velocities in rad/s, B×state_dim.

        :param state: B×state_dim joint positions.
        :param z: B×latent_dim latents in the input's own range [-1, 1]; scaling to a training range is the
            model's business.
        :param embedding: one sentence embedding (E) for every row, one per row (B×E), or None for an
            unconditioned model.
        :param hand: for a model that ``reads_hand``, B flags: 1.0 where the hand is closed, 0.0 where open.
        """

    def decode_twist(self, state: np.ndarray, z: np.ndarray, embedding: np.ndarray | None,
                     hand: np.ndarray | None = None) -> np.ndarray:
        """For a ``"tool_twist"`` model, whose ``decode`` refuses: the tool's twists, B×6 (linear velocity in m/s,
        then angular velocity in rad/s, both in the world frame at the tool), from ``decode``'s arguments."""
        raise LilaError(f"{type(self).__name__} implements no decode_twist (its action: {self.action})")


@dataclass(frozen=True)
class NetworkSpec:
    """The dimensions ``lila train`` asks an architecture's network for."""

    state_dim: int
    latent_dim: int
    hidden: int
    embedding_dim: int
    #: the network also reads the hand's state (1 closed, −1 open) as one more input after the joints'
    #: (``lila train --hand``, which asks it only of the built-in architectures)
    hand: bool = False


class TrainableNetwork(Protocol):
    """What ``lila train --arch NAME`` trains: a ``torch.nn.Module`` built by the ``network(spec)`` callable
    given to ``register_models``. Tensors are grouped by utterance: G groups of S samples share one embedding.

    ``lila train`` writes the folder (``model.safetensors`` from ``state_dict()``, ``model.json`` with
    ``arch`` and the fields of :class:`lila_core.modelfolder.TrainedFolder`); the architecture's model factory
    loads it back.
    """

    def losses(self, states: Any, actions_in: Any, actions: Any, embeddings: Any, zero_rows: int) -> tuple[Any, Any]:
        """(reconstruction loss, z = 0 ⇒ a = 0 loss) for normalised states G×S×n, scaled actions G×S×n (the
        encoder's input), raw actions Δq G×S×n (the target) and embeddings G×E; the second term is computed
        on the first ``zero_rows`` samples of each group (return a zero tensor when it does not apply)."""
        ...

    def latents(self, states: Any, actions_in: Any, embeddings: Any) -> Any:
        """Encoded latents G×S×latent_dim (only for latent_dim > 0): ``lila train`` maps the joystick onto them
        (their 95th percentile per axis, or ``--stick range``'s map per task)."""
        ...

    def state_dict(self) -> dict[str, Any]: ...
