"""Controllers turn an input frame (and the grounded instruction) into a robot command."""
from __future__ import annotations

from abc import ABC, abstractmethod

from .grounding import Grounded
from .inputs import InputFrame
from .robot import Command, RobotBackend, RobotState


class Controller(ABC):
    """``act`` moves the robot; ``preview`` answers what an input would do, without side effects."""

    #: the controller's current mode (e.g. which end-effector axes the joystick drives), logged every step
    mode: str | None = None
    #: how many input axes it reads (None: as many as the device gives); simulated users and docs use it
    input_axes: int | None = None
    #: whether it needs a grounded instruction (the session then adds a grounding if the setup has none)
    needs_language: bool = False
    #: whether the input only gates motion the controller chooses itself (a dead-man's handle, as for the
    #: imitation policy): a person holds it deflected to let the arm go
    deadman: bool = False

    def setup(self, robot: RobotBackend) -> None:
        """Bind to the robot once, before the first step (read its dof, kinematics, limits)."""

    def reset(self, state: RobotState) -> None:
        """Forget per-episode state (modes, filters)."""

    @abstractmethod
    def act(self, state: RobotState, frame: InputFrame, grounded: Grounded | None) -> Command:
        """The command for this step; may update internal state (mode cycling)."""

    @abstractmethod
    def preview(self, state: RobotState, frame: InputFrame, grounded: Grounded | None) -> Command:
        """What ``act`` would command for this input now, leaving the controller unchanged."""

    def preview_many(self, state: RobotState, frames: list[InputFrame], grounded: Grounded | None) -> list[Command]:
        """``preview`` for several candidate inputs; controllers override this to batch the work."""
        return [self.preview(state, f, grounded) for f in frames]

    def preview_each(self, states: list[RobotState], frames: list[InputFrame],
                     grounded: Grounded | None) -> list[Command]:
        """``preview`` of ``frames[i]`` at ``states[i]`` (a simulated user's rollouts); override to batch."""
        return [self.preview(s, f, grounded) for s, f in zip(states, frames)]
