"""The input of a gymnasium environment's session: the agent's latest action, as a device would give it."""
from __future__ import annotations

from lila_core import InputDevice, InputFrame, LilaError


class ActionInput(InputDevice):
    """Holds the frame the environment set for this step: the control's axes, and its events (``gripper``,
    ``mode``) once each. Always fresh: an agent is never a silent device."""

    def __init__(self, config: object = None, fed: bool = False):
        self.axes: tuple[float, ...] = ()
        self.events: frozenset[str] = frozenset()
        self.fed = fed  # an environment sets the actions; named in a setup of lila-run, nobody would

    def open(self) -> None:
        if not self.fed:
            raise LilaError("input 'gym' is a gymnasium environment's agent (lila_gym: gymnasium.make("
                            "'lila/PandaBreakfast-v0')); a lila-run session has none: choose another --input")

    def set(self, axes: tuple[float, ...], events: frozenset[str] = frozenset()) -> None:
        self.axes, self.events = axes, events

    def read(self) -> InputFrame:
        frame = InputFrame(axes=self.axes, events=self.events)
        self.events = frozenset()
        return frame
