"""The page's on-screen 2-axis pad (pointer, touch or arrow keys) as an ordinary input device.

The page sends the pad's position about 20 times a second while it is open and visible, also when the pad is
at rest; a position older than ``fresh_s`` is no data, so a page that stops sending (closed, hidden, its
connection lost) stops the arm through the loop's stale-input rule like any other device. Only the page that
drives the pad is read (see :class:`lila_web.server.OperatorPage`); with ``safety.require_enable`` its frames
carry ``enable`` only while that page's hold-to-move control is held, as a joystick's dead-man button would.
The driving page's Reset, Gripper and Mode buttons come in the pad's frames too, with a fresh position only (the
page sends its position while it is open, also at rest): with the pad as the input, that page is the person's
device, so its reset recovers and homes a real arm as a joystick's reset button would.
"""
from __future__ import annotations

import time

from pydantic import BaseModel, ConfigDict, Field

from lila_core import InputDevice, InputFrame, LilaError

from . import server


class PadConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    fresh_s: float = Field(0.15, gt=0, le=2, description="a pad position older than this is no data")


class WebPad(InputDevice):
    #: a session with this input serves the web page by default (``ui.type: web``)
    needs_display = "web"
    needs_session = True  # it reads the page the session serves
    reconnect = "open the operator's page (its link is above)"

    def __init__(self, config: PadConfig):
        self.config = config
        self.page: server.OperatorPage | None = None

    def controls(self) -> list[str]:
        return ["web pad: drag the pad on the page (or focus it and hold the arrow keys) to move; "
                "the page's buttons: gripper, mode, reset, STOP (Esc)"]

    def from_display(self, source: server.OperatorPage | None) -> None:
        self.page = source

    def open(self) -> None:
        if self.page is None:
            raise LilaError(f"input 'web' reads the operator's page: run with --ui {self.needs_display}")
        self.page.enable_pad()

    @property
    def connected(self) -> bool:  # type: ignore[override]
        return self.page is not None and bool(self.page.clients)

    def read(self) -> InputFrame | None:
        if self.page is None:
            return None
        axes, t, enable = self.page.pad()
        presses = self.page.take_presses()  # the driving page's Reset, Gripper, Mode: this device's own events
        if t is None or time.perf_counter() - t > self.config.fresh_s:
            return None  # no fresh position: a press without one is dropped, never taken as fresh input
        return InputFrame(axes=axes, events=presses | ({"enable"} if enable else set()))

