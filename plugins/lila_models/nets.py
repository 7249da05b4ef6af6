"""The networks, sized as in the paper's appendix: hidden width 30, GELU, FiLM from the sentence embedding.

Every forward takes inputs grouped by utterance — ``x`` of shape (groups, samples, features) with one embedding
per group — so FiLM parameters are computed once per unique utterance and broadcast, never per sample.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

ARCHS = ("lila", "nolang", "imitation", "lila-odd", "nolang-odd", "lila-tool", "nolang-tool")
#: the architectures that read the instruction's embedding
CONDITIONED = ("lila", "imitation", "lila-odd", "lila-tool")
#: decoders odd in z (``LatentAutoencoder``'s ``odd``)
ODD = ("lila-odd", "nolang-odd", "lila-tool", "nolang-tool")
#: decoders whose output is the tool's motion over a window (``TOOL_DIM``: the position's change, then the
#: rotation vector of the orientation's change, both in the world frame), not the joints'
TOOL, TOOL_DIM = ("lila-tool", "nolang-tool"), 6


class FilmGenerator(nn.Module):
    """A two-layer GELU MLP on the sentence embedding, giving FiLM's (gamma, beta)."""

    def __init__(self, embedding_dim: int, hidden: int):
        super().__init__()
        self.body = nn.Sequential(nn.Linear(embedding_dim, hidden), nn.GELU(), nn.Linear(hidden, hidden), nn.GELU())
        self.gamma = nn.Linear(hidden, hidden)
        self.beta = nn.Linear(hidden, hidden)

    def forward(self, embedding: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.body(embedding)
        return self.gamma(h).unsqueeze(-2), self.beta(h).unsqueeze(-2)  # broadcast over a group's samples


def _film(h: torch.Tensor, film: tuple[torch.Tensor, torch.Tensor] | None) -> torch.Tensor:
    return h if film is None else film[0] * h + film[1]


class LatentAutoencoder(nn.Module):
    """Encoder (s, a) -> z and decoder (s, z) -> a; FiLM after the first block of each when ``film``.

    ``odd``: the decoder is g(s, z) − g(s, −z) for the paper's decoder g, so opposite inputs command exactly
    opposite motions and z = 0 commands none, by construction rather than by a loss term (the z = 0 term is then
    zero and not computed). ``action_dim``: the action's size when it is not the state's (a tool's motion).
    ``hand``: encoder and decoder also read the hand's state (1 closed, −1 open) after the joints, so postures the
    arm passes both empty-handed and holding the object can move differently (``lila train --hand``).
    """

    def __init__(self, state_dim: int, latent_dim: int, hidden: int = 30, embedding_dim: int = 384,
                 film: bool = True, odd: bool = False, action_dim: int | None = None, hand: bool = False):
        super().__init__()
        self.state_dim, self.latent_dim, self.hidden, self.odd = state_dim, latent_dim, hidden, odd
        self.action_dim = action = action_dim or state_dim
        #: the inputs read as the state: the joints, and the hand's state after them with ``hand``
        self.state_in = state_dim + int(hand)
        self.enc_in = nn.Sequential(nn.Linear(self.state_in + action, hidden), nn.GELU(), nn.Linear(hidden, hidden))
        self.enc_out = nn.Linear(hidden, latent_dim)
        self.dec_first = nn.Linear(self.state_in + latent_dim, hidden)
        self.dec_mid = nn.Linear(hidden, hidden)
        self.dec_out = nn.Linear(hidden, action)
        self.enc_film = FilmGenerator(embedding_dim, hidden) if film else None
        self.dec_film = FilmGenerator(embedding_dim, hidden) if film else None

    def films(self, embedding: torch.Tensor | None):
        if self.enc_film is None or self.dec_film is None or embedding is None:  # both built, or neither
            return None, None
        return self.enc_film(embedding), self.dec_film(embedding)

    def encode(self, s: torch.Tensor, a: torch.Tensor, film) -> torch.Tensor:
        return self.enc_out(F.gelu(_film(self.enc_in(torch.cat([s, a], -1)), film)))

    def latents(self, s: torch.Tensor, a_in: torch.Tensor, embedding: torch.Tensor | None) -> torch.Tensor:
        return self.encode(s, a_in, self.films(embedding)[0])

    def _dec_tail(self, h: torch.Tensor, film) -> torch.Tensor:
        # the layers' own products (nn.Linear's forward is F.linear), called directly: at control time a module's
        # call costs more than its product
        mid, out = self.dec_mid, self.dec_out
        return F.linear(F.gelu(_film(F.linear(F.gelu(h), mid.weight, mid.bias), film)), out.weight, out.bias)

    def _from_halves(self, h_state: torch.Tensor, h_z: torch.Tensor, film) -> torch.Tensor:
        """The decoding from the first layer's state part (bias included) and latent part."""
        out = self._dec_tail(h_state + h_z, film)
        return out - self._dec_tail(h_state - h_z, film) if self.odd else out

    def decode(self, s: torch.Tensor, z: torch.Tensor, film) -> torch.Tensor:
        if not self.odd:  # one product over (s, z): the bundled models' decoding, bit for bit
            return self._dec_tail(self.dec_first(torch.cat([s, z], -1)), film)
        w = self.dec_first.weight
        return self._from_halves(F.linear(s, w[:, : self.state_in], self.dec_first.bias),
                                 F.linear(z, w[:, self.state_in:]), film)

    def losses(self, s: torch.Tensor, a_in: torch.Tensor, a: torch.Tensor, embedding: torch.Tensor | None,
               zero_rows: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Reconstruction MSE, and the z = 0 ⇒ a = 0 term on the first ``zero_rows`` samples of each group.

        Every window of a state shares its zero-input decoding, so a tenth of the rows estimates that term
        without bias; the first decoder layer is split so the state half is computed once for both passes.
        """
        enc_film, dec_film = self.films(embedding)
        z = self.encode(s, a_in, enc_film)
        w = self.dec_first.weight
        h_state = F.linear(s, w[:, : self.state_in], self.dec_first.bias)
        recon = self._from_halves(h_state, F.linear(z, w[:, self.state_in:]), dec_film)
        if self.odd:
            return F.mse_loss(recon, a), torch.zeros((), dtype=s.dtype)
        zero = self._dec_tail(h_state[:, :zero_rows], dec_film)
        return F.mse_loss(recon, a), zero.pow(2).mean()


class ImitationPolicy(nn.Module):
    """One MLP (state -> action) with the encoder + decoder's depth; FiLM after its first block."""

    def __init__(self, state_dim: int, hidden: int = 30, embedding_dim: int = 384):
        super().__init__()
        self.state_dim, self.latent_dim, self.hidden = state_dim, 0, hidden
        self.first = nn.Sequential(nn.Linear(state_dim, hidden), nn.GELU(), nn.Linear(hidden, hidden))
        self.rest = nn.Sequential(nn.GELU(), nn.Linear(hidden, hidden), nn.GELU(), nn.Linear(hidden, hidden),
                                  nn.GELU(), nn.Linear(hidden, hidden), nn.GELU(), nn.Linear(hidden, state_dim))
        self.film = FilmGenerator(embedding_dim, hidden)

    def act(self, s: torch.Tensor, film) -> torch.Tensor:
        return self.rest(_film(self.first(s), film))

    def losses(self, s, a_in, a, embedding, zero_rows):  # type: ignore[no-untyped-def]
        return F.mse_loss(self.act(s, self.film(embedding)), a), torch.zeros((), dtype=s.dtype)


def build(arch: str, state_dim: int, latent_dim: int, hidden: int, embedding_dim: int,
          hand: bool = False) -> LatentAutoencoder | ImitationPolicy:
    if arch in ARCHS and arch != "imitation":
        return LatentAutoencoder(state_dim, latent_dim, hidden, embedding_dim, film=arch.startswith("lila"),
                                 odd=arch in ODD, action_dim=TOOL_DIM if arch in TOOL else None, hand=hand)
    if hand:
        raise ValueError("the hand's state is an input of the latent-action decoders, not of a policy")
    if arch == "imitation":
        return ImitationPolicy(state_dim, hidden, embedding_dim)
    raise ValueError(f"unknown architecture {arch!r}; expected one of {', '.join(ARCHS)}")


def network(arch: str):  # type: ignore[no-untyped-def]
    """The ``network(spec)`` callable ``register_models`` takes, so ``lila train --arch`` can train ``arch``."""
    def make(spec) -> nn.Module:  # type: ignore[no-untyped-def]
        return build(arch, spec.state_dim, spec.latent_dim, spec.hidden, spec.embedding_dim, spec.hand)
    return make
