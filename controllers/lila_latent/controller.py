"""Controllers around a model folder, of any architecture a plugin registers (``lila_core.load_model``).

``lila`` / ``nolang``: the joystick axes are the latent action z in [-1, 1]; the decoder, conditioned on the
grounded exemplar for ``lila``, gives joint velocities. With no accepted instruction a language-conditioned
controller holds still. All-zero input commands exactly zero. A model that reads the hand's state (``lila train
--hand``) is told it from the gripper's opening.

``imitation``: a policy (a model with no latent input) drives the arm by itself toward the instructed task
while the person holds the joystick deflected (the deflection scales the speed, like a dead-man's handle);
releasing it stops the arm.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from lila_core import Command, ConfigError, Controller, Grounded, InputFrame, LilaError, RobotBackend, RobotState
from lila_core.modelfolder import configured_model, fit_to_arm


class LearnedConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    model: Path = Field(description="model folder (`lila train`, or any architecture a plugin registers)")
    speed: float = Field(1.0, gt=0, le=5, description="multiplies the decoded joint velocities")
    force: bool = Field(False, description="drive a model recorded on an arm with other joint limits anyway")
    hand_closed_below_m: float = Field(0.06, gt=0, description="for a model that reads the hand's state "
                                       "(`lila train --hand`): the hand counts as closed while its opening is "
                                       "below this (m), wider than anything it holds")


class LearnedController(Controller):
    #: True: drives a policy (latent_dim 0) by deflection; False: the axes are the latent action
    policy: bool = False

    def __init__(self, config: LearnedConfig):
        self.config = config
        self.model = configured_model(config.model)
        name = type(self).__name__.removesuffix("Controller").lower()
        if self.policy != (self.model.latent_dim == 0):
            want = "a policy with no latent input" if self.policy else "a latent-action decoder (latent_dim >= 1)"
            raise ConfigError(f"controller.model: the {name} controller drives {want}; {config.model} has "
                              f"latent_dim {self.model.latent_dim}")
        if self.model.action == "tool_twist":
            other = "lila-tool" if self.model.conditioned else "nolang-tool"
            raise ConfigError(f"controller.model: {config.model} is a tool-space decoder (its output is the tool's "
                              f"motion, not the joints'); drive it with --controller {other}")
        if self.model.action != "joint_velocity":
            raise ConfigError(f"controller.model: {config.model} decodes {self.model.action}; this controller "
                              "drives joint velocities")
        if bool(self.model.conditioned) != self.needs_language and not self.policy:
            other = "lila" if self.model.conditioned else "nolang"
            raise ConfigError(f"controller.model: {config.model} is {'' if self.model.conditioned else 'not '}"
                              f"language-conditioned; drive it with --controller {other}")
        self.mode = None
        self.needs_language = bool(self.model.conditioned)
        self.input_axes = self.model.latent_dim or 1

    def setup(self, robot: RobotBackend) -> None:
        fit_to_arm(self.model, robot, self.config.model, self.config.force)

    def _embedding(self, grounded: Grounded | None) -> np.ndarray | None:
        if not self.model.conditioned:
            return None
        if grounded is None or not grounded.accepted or grounded.embedding is None:
            return None
        return grounded.embedding

    def _hand(self, states: list[RobotState]) -> np.ndarray | None:
        """The hand's state at each state (1.0 closed) for a model that reads it, else None."""
        if not self.model.reads_hand:
            return None
        return np.array([s.gripper < self.config.hand_closed_below_m for s in states], dtype=np.float32)

    def _decode(self, q: np.ndarray, axes: np.ndarray, embedding: np.ndarray | None,
                hand: np.ndarray | None) -> np.ndarray:
        """rad/s (B×n), times ``speed``, at one state (n) or one state per input (B×n) for B inputs (B×k axes in
        [-1, 1]); ``hand``: the hand's state at each (``_hand``)."""
        b, d = axes.shape[0], self.model.latent_dim
        z = np.zeros((b, d), dtype=np.float32)
        k = min(axes.shape[1], d)
        z[:, :k] = axes[:, :k]
        q = np.asarray(q, dtype=np.float32)
        states = q if q.ndim == 2 else np.repeat(q[None], b, axis=0)
        v = np.asarray(self.model.decode(states, z, embedding) if hand is None else
                       self.model.decode(states, z, embedding, hand), dtype=np.float64)
        if v.shape != (b, self.model.state_dim):
            raise LilaError(f"the model returned velocities of shape {v.shape}, expected {(b, self.model.state_dim)}")
        return v * self.config.speed

    def preview(self, state: RobotState, frame: InputFrame, grounded: Grounded | None) -> Command:
        dof = self.model.state_dim
        embedding = self._embedding(grounded)
        axes = np.asarray(frame.axes, dtype=np.float64).reshape(1, -1)
        if (self.model.conditioned and embedding is None) or not np.any(axes):
            return Command(joint_velocity=np.zeros(dof), info={"waiting": embedding is None})
        if self.policy:
            gate = float(min(1.0, np.max(np.abs(axes))))
            v = self._decode(state.q, np.zeros((1, 0)), embedding, None)[0] * gate
        else:
            v = self._decode(state.q, axes, embedding, self._hand([state]))[0]
        return Command(joint_velocity=v)

    def act(self, state: RobotState, frame: InputFrame, grounded: Grounded | None) -> Command:
        return self.preview(state, frame, grounded)

    def preview_many(self, state: RobotState, frames: list[InputFrame], grounded: Grounded | None) -> list[Command]:
        """One batched decode for all candidate inputs (the simulated user asks for many each decision)."""
        return self.preview_each([state] * len(frames), frames, grounded)

    def preview_each(self, states: list[RobotState], frames: list[InputFrame],
                     grounded: Grounded | None) -> list[Command]:
        """One batched decode of every (state, input) pair (the simulated user's rollouts)."""
        embedding = self._embedding(grounded)
        if (self.model.conditioned and embedding is None) or self.policy or not frames:
            return [self.preview(s, f, grounded) for s, f in zip(states, frames)]
        axes = np.zeros((len(frames), max(1, self.model.latent_dim)))
        for i, f in enumerate(frames):
            k = min(len(f.axes), axes.shape[1])
            axes[i, :k] = f.axes[:k]
        v = self._decode(np.stack([s.q for s in states]), axes, embedding, self._hand(states))
        v[~np.any(axes, axis=1)] = 0.0
        return [Command(joint_velocity=row) for row in v]


class LilaController(LearnedController):
    needs_language = True


class NoLangController(LearnedController):
    needs_language = False


class ImitationController(LearnedController):
    policy = True
    needs_language = True
    deadman = True
