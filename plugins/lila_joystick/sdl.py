"""SDL 2 joysticks and gamepads through pygame, with hot-plug; headless (SDL's dummy video driver)."""
from __future__ import annotations

import os

from lila_core import LilaError


class SdlJoystick:
    def __init__(self, selector: str):
        self.selector = selector
        self.stick = None
        self.connected = False
        self.axes: dict[int, float] = {}
        self.buttons: dict[int, bool] = {}

    def open(self) -> None:
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        try:
            import pygame
        except ImportError:
            raise LilaError("joystick: the sdl backend needs pygame (pip install pygame)") from None
        self.pg = pygame
        pygame.display.init()
        pygame.joystick.init()
        if not self._select():
            names = [pygame.joystick.Joystick(i).get_name() for i in range(pygame.joystick.get_count())]
            raise LilaError(f"joystick: no SDL joystick matches {self.selector!r} (found: "
                            f"{', '.join(names) or 'none'}); use --input keyboard, or --set input.backend=linux-js")

    def _select(self) -> bool:
        pg = self.pg
        for i in range(pg.joystick.get_count()):
            stick = pg.joystick.Joystick(i)
            if self.selector == str(i) or self.selector.lower() in stick.get_name().lower():
                self.stick, self.connected = stick, True
                return True
        return False

    def poll(self) -> bool:
        pg = self.pg
        for event in pg.event.get():
            if event.type == pg.JOYDEVICEREMOVED and self.stick is not None and \
                    event.instance_id == self.stick.get_instance_id():
                self.stick, self.connected = None, False
            elif event.type == pg.JOYDEVICEADDED and self.stick is None:
                self._select()
        if self.stick is None:
            return False
        self.axes = {i: self.stick.get_axis(i) for i in range(self.stick.get_numaxes())}
        self.buttons = {i: bool(self.stick.get_button(i)) for i in range(self.stick.get_numbuttons())}
        return True

    def close(self) -> None:
        if getattr(self, "pg", None) is not None:
            self.pg.joystick.quit()
