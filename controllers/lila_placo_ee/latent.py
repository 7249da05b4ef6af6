"""``lila-tool`` / ``nolang-tool``: end-effector control whose twist a latent-action model decodes from the stick.

A tool-space decoder (a model whose ``LatentActionModel.action`` is ``"tool_twist"``, such as ``lila train --arch
lila-tool``) learned how the tool moved along the demonstrations rather than how the joints did. Its twist goes
through the same QP as ``endeff`` (``TwistSolver``), which chooses the joints under their limits. As for ``lila``
and ``nolang``: the axes are the latent action in [-1, 1], a language-conditioned model holds still until an
instruction is accepted, and all-zero input commands exactly zero.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import Field

from lila_core import Command, ConfigError, Controller, Grounded, InputFrame, LilaError, RobotBackend, RobotState
from lila_core.modelfolder import configured_model, fit_to_arm

from .controller import TwistSolver, TwistSolverConfig


class LatentToolConfig(TwistSolverConfig):
    model: Path | None = Field(None, description="model folder of a tool-space decoder (`lila train --arch "
                                                 "lila-tool --robot panda-bullet`; none is bundled)")
    speed: float = Field(1.0, gt=0, le=5, description="multiplies the decoded twist")
    force: bool = Field(False, description="drive a model recorded on an arm with other joint limits anyway")
    hand_closed_below_m: float = Field(0.06, gt=0, description="for a model that reads the hand's state "
                                       "(`lila train --hand`): the hand counts as closed while its opening is "
                                       "below this (m), wider than anything it holds")


class LatentToolController(Controller):
    needs_language: bool = True

    def __init__(self, config: LatentToolConfig):
        self.config, self.mode = config, None
        name = "lila-tool" if self.needs_language else "nolang-tool"
        if config.model is None:
            raise ConfigError(f"controller.model: required: {name} drives a tool-space decoder, and none is bundled; "
                              f"train one (lila train --arch {name} --robot panda-bullet) and give --model DIR")
        self.folder: Path = config.model
        self.model = configured_model(config.model)
        if self.model.action != "tool_twist":
            other = ("; drive it with --controller " + ("lila" if self.model.conditioned else "nolang")
                     if self.model.action == "joint_velocity" else "")
            what = "joint velocities" if self.model.action == "joint_velocity" else self.model.action
            raise ConfigError(f"controller.model: {config.model} decodes {what}, not "
                              f"the tool's motion: {name} drives a tool-space decoder (lila train --arch {name})"
                              f"{other}")
        if self.model.latent_dim < 1:
            raise ConfigError(f"controller.model: {config.model} has no latent input for the stick")
        if bool(self.model.conditioned) != self.needs_language:
            other = "lila-tool" if self.model.conditioned else "nolang-tool"
            raise ConfigError(f"controller.model: {config.model} is {'' if self.model.conditioned else 'not '}"
                              f"language-conditioned; drive it with --controller {other}")
        self.input_axes = self.model.latent_dim

    def setup(self, robot: RobotBackend) -> None:
        fit_to_arm(self.model, robot, self.folder, self.config.force)
        self.solver = TwistSolver(robot, "lila-tool" if self.needs_language else "nolang-tool", self.config)

    def _twists(self, states: np.ndarray, frames: list[InputFrame], grounded: Grounded | None,
                hand: np.ndarray | None) -> np.ndarray:
        """The decoded twists (B×6, times ``speed``) of B inputs at B states (``hand``: the hand's state at each,
        1.0 closed, for a model that reads it); zero for a zero input, and for all while a language-conditioned
        model has no accepted instruction."""
        z = np.zeros((len(frames), self.model.latent_dim), dtype=np.float32)
        for i, f in enumerate(frames):
            k = min(len(f.axes), z.shape[1])
            z[i, :k] = f.axes[:k]
        embedding = grounded.embedding if grounded is not None and grounded.accepted else None
        moving = np.any(z, axis=1)
        if (self.model.conditioned and embedding is None) or not moving.any():
            return np.zeros((len(frames), 6))
        args = (states.astype(np.float32), z, embedding if self.model.conditioned else None)
        twist = np.asarray(self.model.decode_twist(*args) if hand is None else self.model.decode_twist(*args, hand),
                           dtype=np.float64)
        if twist.shape != (len(frames), 6):
            raise LilaError(f"the model returned twists of shape {twist.shape}, expected {(len(frames), 6)}")
        twist[~moving] = 0.0
        return twist * self.config.speed

    def preview_each(self, states: list[RobotState], frames: list[InputFrame],
                     grounded: Grounded | None) -> list[Command]:
        """One batched decode of every (state, input) pair, each twist then through the QP at its state."""
        if not frames:
            return []
        qs = np.stack([np.asarray(s.q, dtype=np.float64) for s in states])
        hand = (np.array([s.gripper < self.config.hand_closed_below_m for s in states], dtype=np.float32)
                if self.model.reads_hand else None)
        twists = self._twists(qs, frames, grounded, hand)
        return [Command(joint_velocity=self.solver.solve(q, t), ee_twist=t) for q, t in zip(qs, twists)]

    def preview_many(self, state: RobotState, frames: list[InputFrame], grounded: Grounded | None) -> list[Command]:
        return self.preview_each([state] * len(frames), frames, grounded)

    def preview(self, state: RobotState, frame: InputFrame, grounded: Grounded | None) -> Command:
        return self.preview_each([state], [frame], grounded)[0]

    def act(self, state: RobotState, frame: InputFrame, grounded: Grounded | None) -> Command:
        return self.preview(state, frame, grounded)


class LilaToolController(LatentToolController):
    needs_language = True


class NoLangToolController(LatentToolController):
    needs_language = False
