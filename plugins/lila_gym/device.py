"""The input of a gymnasium environment's session: the agent's latest action, as a device would give it."""
from __future__ import annotations

from lila_core import InputDevice, InputFrame


class ActionInput(InputDevice):
    """Holds the frame the environment set for this step: the control's axes, and its events (``gripper``,
    ``mode``) once each. Always fresh: an agent is never a silent device."""

    def __init__(self, config: object = None):
        self.axes: tuple[float, ...] = ()
        self.events: frozenset[str] = frozenset()

    def set(self, axes: tuple[float, ...], events: frozenset[str] = frozenset()) -> None:
        self.axes, self.events = axes, events

    def read(self) -> InputFrame:
        frame = InputFrame(axes=self.axes, events=self.events)
        self.events = frozenset()
        return frame
