"""From raw joystick state to an InputFrame: axis selection, inversion, deadband, scale, buttons, dead-man."""
from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, field_validator

from lila_core import CORE_EVENTS, InputFrame


class JoystickConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    backend: str = Field("linux-js", description="linux-js (the kernel's event stream) or sdl (pygame)")
    device: str = Field("/dev/input/js0", description="linux-js: device path; sdl: index or part of the name")
    axes: list[int] = Field(default_factory=lambda: [0, 1], description="device axes that become the input axes")
    invert: list[int] = Field(default_factory=list, description="input axes to invert (index into axes)")
    deadband: float = Field(0.1, ge=0, lt=1, description="|value| below this is 0; the rest is rescaled")
    scale: float = Field(1.0, gt=0, le=1, description="multiplies every axis after the deadband")
    buttons: dict[int, str] = Field(default_factory=lambda: {0: "gripper", 1: "mode", 2: "reset", 3: "stop"},
                                    description="device button -> event emitted when it is pressed")
    button_axes: list[int] = Field(default_factory=list, description="device buttons read as further axes after "
                                   "``axes``: 1 while held, 0 released (switch boxes whose switches are buttons)")
    require_enable: int | None = Field(None, ge=0, description="a dead-man button that must be held to move")
    reconnect_s: float = Field(1.0, gt=0, le=30, description="how often to look for an unplugged device")

    @field_validator("backend")
    @classmethod
    def _backend(cls, v: str) -> str:
        if v not in ("linux-js", "sdl"):
            raise ValueError("must be linux-js or sdl")
        return v

    @field_validator("buttons")
    @classmethod
    def _events(cls, v: dict[int, str]) -> dict[int, str]:
        for event in v.values():
            if not event or not event.replace("_", "").replace("-", "").isalnum():
                raise ValueError(f"{event!r} is not an event name (core events: {', '.join(sorted(CORE_EVENTS))})")
        return v


def deadband(x: float, band: float) -> float:
    """0 inside the band; outside it, rescaled so the output is continuous and reaches ±1 at ±1."""
    if abs(x) <= band:
        return 0.0
    return (abs(x) - band) / (1.0 - band) * (1.0 if x > 0 else -1.0)


class Mapper:
    """Holds the previous buttons so a press emits its event once."""

    def __init__(self, config: JoystickConfig):
        self.config = config
        self.previous: dict[int, bool] = {}

    def frame(self, axes: dict[int, float], buttons: dict[int, bool]) -> InputFrame:
        c = self.config
        out = []
        for i, device_axis in enumerate(c.axes):
            v = max(-1.0, min(1.0, axes.get(device_axis, 0.0)))
            v = deadband(v, c.deadband) * c.scale
            out.append(-v if i in c.invert else v)
        out.extend(1.0 if buttons.get(b) else 0.0 for b in c.button_axes)
        events = {event for b, event in c.buttons.items() if buttons.get(b) and not self.previous.get(b)}
        self.previous = dict(buttons)
        if c.require_enable is not None:
            if buttons.get(c.require_enable):
                events.add("enable")
            else:
                out = [0.0] * len(out)
        return InputFrame(axes=tuple(out), events=frozenset(events))
