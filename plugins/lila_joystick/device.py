"""The ``joystick`` input: either backend, mapped to axes and events; the held state is a fresh frame every read."""
from __future__ import annotations

from lila_core import InputDevice, InputFrame

from .linux_js import LinuxJs
from .mapping import JoystickConfig, Mapper
from .sdl import SdlJoystick


class JoystickInput(InputDevice):
    def __init__(self, config: JoystickConfig):
        self.config = config
        self.mapper = Mapper(config)
        self.backend = (LinuxJs(config.device, config.reconnect_s) if config.backend == "linux-js"
                        else SdlJoystick(config.device))

    def open(self) -> None:
        self.backend.open()

    def read(self) -> InputFrame | None:
        live = self.backend.poll()
        self.connected = self.backend.connected
        if not live:
            return None
        return self.mapper.frame(self.backend.axes, self.backend.buttons)

    def close(self) -> None:
        self.backend.close()

    def controls(self) -> list[str]:
        c = self.config
        buttons = ", ".join(f"button {b} {event}" for b, event in sorted(c.buttons.items()))
        held = f"; hold button {c.require_enable} to move" if c.require_enable is not None else ""
        return [f"joystick {c.device}: axes {c.axes} move; {buttons}{held}"]
