"""The ``can`` input: axes and buttons decoded from CAN frames with a configurable layout."""
from __future__ import annotations

import time

from pydantic import BaseModel, ConfigDict, Field

from lila_core import InputDevice, InputFrame, LilaError

from .layout import Signal, generic_joystick
from .reader import CanReader


class CanConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    interface: str = Field("socketcan", description="python-can interface: socketcan, pcan, kvaser, virtual, …")
    channel: str = Field("can0", description="bus channel (can0, PCAN_USBBUS1, …)")
    bitrate: int | None = Field(None, gt=0, description="bit rate, for interfaces that set it")
    profile: str | None = Field("generic-joystick", description="a built-in layout; axes/buttons override it")
    axes: list[Signal] | None = Field(None, description="one signal per input axis, scaled to [-1, 1]")
    buttons: dict[str, Signal] | None = Field(None, description="event name -> the bit that reports it")
    deadband: float = Field(0.05, ge=0, lt=1)
    frame_timeout_s: float = Field(0.25, gt=0, le=5, description="no frame for this long: no input, disconnected")
    reconnect_s: float = Field(1.0, gt=0, le=30, description="how often to reopen a failed bus")


def layout(config: CanConfig) -> tuple[list[Signal], dict[str, Signal]]:
    axes, buttons = generic_joystick() if config.profile == "generic-joystick" else ([], {})
    if config.profile not in (None, "generic-joystick"):
        raise LilaError(f"can: unknown profile {config.profile!r}; available: generic-joystick")
    return (config.axes if config.axes is not None else axes,
            config.buttons if config.buttons is not None else buttons)


class CanInput(InputDevice):
    def __init__(self, config: CanConfig):
        self.config = config
        self.axes, self.buttons = layout(config)
        if not self.axes:
            raise LilaError("can: no axes configured (set input.axes or a profile)")
        signals = {f"axis{i}": s for i, s in enumerate(self.axes)}
        signals.update({f"button:{name}": s for name, s in self.buttons.items()})
        self.reader = CanReader(config.interface, config.channel, config.bitrate, signals)
        self.pressed: dict[str, bool] = {}
        self.retry_at: float | None = None

    def open(self) -> None:
        self.reader.open()

    def _recover(self) -> None:
        """After a bus failure, reopen the bus every ``reconnect_s`` (an adapter plugged back in recovers)."""
        if self.reader.error is None:
            self.retry_at = None
            return
        now = time.monotonic()
        if self.retry_at is None or now < self.retry_at:
            self.retry_at = self.retry_at or now + self.config.reconnect_s
            return
        self.retry_at = now + self.config.reconnect_s
        self.reader.close()
        try:
            self.reader.open()
        except LilaError:
            pass

    def read(self) -> InputFrame | None:
        self._recover()
        values = self.reader.snapshot(self.config.frame_timeout_s)
        self.connected = values is not None
        if values is None:
            self.pressed = {}
            return None
        d = self.config.deadband
        axes = []
        for i in range(len(self.axes)):
            v = max(-1.0, min(1.0, values.get(f"axis{i}", 0.0)))
            axes.append(0.0 if abs(v) <= d else (abs(v) - d) / (1 - d) * (1 if v > 0 else -1))
        events = set()
        for name in self.buttons:
            down = bool(values.get(f"button:{name}", 0.0))
            if down and not self.pressed.get(name):
                events.add(name)
            self.pressed[name] = down
        return InputFrame(axes=tuple(axes), events=frozenset(events))

    def close(self) -> None:
        self.reader.close()
