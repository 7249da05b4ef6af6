"""Controllers around a trained model folder.

``lila`` / ``nolang``: the joystick axes are the latent action z (scaled to the range the encoder used in
training); the decoder, conditioned on the grounded exemplar for ``lila``, gives joint velocities. With no
accepted instruction a language-conditioned controller holds still. All-zero input commands exactly zero.

``imitation``: the policy drives the arm by itself toward the instructed task while the person holds the
joystick deflected (the deflection scales the speed, like a dead-man's handle); releasing it stops the arm.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from lila_core import Command, ConfigError, Controller, Grounded, InputFrame, LilaError, RobotBackend, RobotState


class LearnedConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    model: Path = Field(description="model folder from `lila train`")
    speed: float = Field(1.0, gt=0, le=5, description="multiplies the decoded joint velocities")


class LearnedController(Controller):
    arch: str = "lila"

    def __init__(self, config: LearnedConfig):
        self.config = config
        from lila_models.runtime import TrainedModel  # torch loads only when a learned controller is used

        try:
            self.model = TrainedModel.from_folder(config.model, self.arch)
        except LilaError as exc:
            raise ConfigError(f"controller.model: {exc}") from None
        self.mode = None
        self.needs_language = self.model.conditioned
        self.input_axes = self.model.latent_dim or 1

    def setup(self, robot: RobotBackend) -> None:
        if robot.dof != self.model.state_dim:
            raise LilaError(f"the model in {self.config.model} drives {self.model.state_dim} joints, the robot "
                            f"has {robot.dof}")

    def _embedding(self, grounded: Grounded | None) -> np.ndarray | None:
        if not self.model.conditioned:
            return None
        if grounded is None or not grounded.accepted or grounded.embedding is None:
            return None
        return grounded.embedding

    def preview(self, state: RobotState, frame: InputFrame, grounded: Grounded | None) -> Command:
        dof = self.model.state_dim
        embedding = self._embedding(grounded)
        axes = np.asarray(frame.axes, dtype=np.float64)
        if (self.model.conditioned and embedding is None) or not np.any(axes):
            return Command(joint_velocity=np.zeros(dof), info={"waiting": embedding is None})
        if self.arch == "imitation":
            gate = float(min(1.0, np.max(np.abs(axes))))
            v = self.model.velocity(state.q, np.zeros(0), embedding) * gate
        else:
            v = self.model.velocity(state.q, axes, embedding)
        return Command(joint_velocity=v * self.config.speed)

    def act(self, state: RobotState, frame: InputFrame, grounded: Grounded | None) -> Command:
        return self.preview(state, frame, grounded)

    def preview_many(self, state: RobotState, frames: list[InputFrame], grounded: Grounded | None) -> list[Command]:
        """One batched decode for all candidate inputs (the simulated user asks for many each decision)."""
        embedding = self._embedding(grounded)
        if (self.model.conditioned and embedding is None) or self.arch == "imitation":
            return [self.preview(state, f, grounded) for f in frames]
        axes = np.zeros((len(frames), self.model.latent_dim))
        for i, f in enumerate(frames):
            k = min(len(f.axes), self.model.latent_dim)
            axes[i, :k] = f.axes[:k]
        v = self.model.velocities(state.q, axes, embedding) * self.config.speed
        v[~np.any(axes, axis=1)] = 0.0
        return [Command(joint_velocity=row) for row in v]


class LilaController(LearnedController):
    arch = "lila"
    needs_language = True


class NoLangController(LearnedController):
    arch = "nolang"


class ImitationController(LearnedController):
    arch = "imitation"
    needs_language = True
