"""Terminal keyboard input: arrows or WASD for the axes, space gripper, m mode, r reset, Esc stop, and i to
type a new instruction (Enter sends it, Esc cancels).

Terminals send key presses, never releases; a held key arrives as an auto-repeat stream. A key therefore counts
as held from its first press for ``hold_s`` (long enough to bridge the terminal's auto-repeat delay) and, once
repeats arrive, for ``repeat_hold_s`` after the latest one. Event keys fire once per press, not per repeat.
"""
from __future__ import annotations

import os
import select
import sys
import termios
import tty

from pydantic import BaseModel, ConfigDict, Field

import lila_core
from lila_core import InputDevice, InputFrame, LilaError

from .keys import decode

#: key -> (axis index, direction)
AXIS_KEYS = {"right": (0, 1.0), "d": (0, 1.0), "left": (0, -1.0), "a": (0, -1.0),
             "up": (1, 1.0), "w": (1, 1.0), "down": (1, -1.0), "s": (1, -1.0)}
EVENT_KEYS = {"space": "gripper", "m": "mode", "r": "reset", "esc": "stop"}


class KeyboardConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    device: str | None = Field(None, description="terminal device to read (default: this terminal's stdin)")
    axes: int = Field(2, ge=1, le=2, description="number of axes to report (1 uses left/right only)")
    speed: float = Field(1.0, gt=0, le=1, description="axis value while a key is held")
    hold_s: float = Field(0.5, gt=0, le=2, description="a first press counts as held this long")
    repeat_hold_s: float = Field(0.12, gt=0, le=1, description="held this long after each auto-repeat")


class KeyboardInput(InputDevice):
    #: the session's console stays off: this device reads the terminal, instructions included
    reads_terminal = True

    def controls(self) -> list[str]:
        move = "left/right (a/d)" if self.config.axes == 1 else "arrows or w/a/s/d"
        return [f"keys: {move} move | space gripper | m mode | r reset | Esc STOP | i type an instruction"]

    def __init__(self, config: KeyboardConfig):
        self.config = config
        self.context = None
        self.typing: str | None = None  # the instruction being typed, or None
        self.fd: int | None = None
        self._own_fd = False
        self._saved: list | None = None
        self.held_until: dict[str, float] = {}

    def attach(self, context) -> None:  # type: ignore[no-untyped-def]
        self.context = context

    def _text(self, data: bytes) -> None:
        """Bytes while typing an instruction: Enter sends it, Esc cancels, Backspace deletes."""
        for b in data:
            if b in (0x0A, 0x0D):
                text, self.typing = (self.typing or "").strip(), None
                if text and self.context is not None:
                    self.context.submit_instruction(text)
                sys.stderr.write("\n")
                return
            if b == 0x1B:
                self.typing = None
                sys.stderr.write("  (cancelled)\n")
                return
            if b in (0x7F, 0x08):
                self.typing = (self.typing or "")[:-1]
            elif 0x20 <= b < 0x7F:
                self.typing = (self.typing or "") + chr(b)
        sys.stderr.write(f"\rinstruction> {self.typing}\x1b[K")
        sys.stderr.flush()

    def open(self) -> None:
        if self.config.device:
            try:
                self.fd = os.open(self.config.device, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY)
            except OSError as exc:
                raise LilaError(f"keyboard: cannot open {self.config.device}: {exc.strerror}") from None
            self._own_fd = True
        else:
            self.fd = sys.stdin.fileno()
        if not os.isatty(self.fd):
            self.close()
            raise LilaError("keyboard: input is not a terminal; run lila-run in a terminal (SSH works), "
                            "or use --input replay --set input.path=FILE")
        self._saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)  # keys arrive one by one, no echo; Ctrl-C still interrupts
        attrs = termios.tcgetattr(self.fd)
        attrs[3] &= ~termios.ECHO
        termios.tcsetattr(self.fd, termios.TCSANOW, attrs)

    def _drain(self) -> bytes | None:
        chunks = []
        while True:
            ready, _, _ = select.select([self.fd], [], [], 0)
            if not ready:
                break
            try:
                data = os.read(self.fd, 1024)  # type: ignore[arg-type]
            except BlockingIOError:
                break
            except OSError:
                data = b""
            if not data:
                self.connected = False
                return None if not chunks else b"".join(chunks)
            chunks.append(data)
        return b"".join(chunks)

    def read(self) -> InputFrame | None:
        if self.fd is None or not self.connected:
            return None
        data = self._drain()
        if data is None:
            return None
        now = lila_core.now()
        events: set[str] = set()
        if self.typing is None and b"i" in data:
            data, rest = data[: data.index(b"i")], data[data.index(b"i") + 1:]
            self.typing = ""
            self.held_until.clear()
            self._text(rest)
        elif self.typing is not None:
            self._text(data)
            data = b""
        if self.typing is not None:
            return InputFrame(axes=(0.0,) * self.config.axes)  # hands off the arm while typing
        for key in decode(data):
            held = self.held_until.get(key, -1.0) >= now
            if key in AXIS_KEYS or key in EVENT_KEYS:
                if key in EVENT_KEYS and not held:
                    events.add(EVENT_KEYS[key])
                self.held_until[key] = now + (self.config.repeat_hold_s if held else self.config.hold_s)
        axes = [0.0] * self.config.axes
        for key, (index, sign) in AXIS_KEYS.items():
            if index < self.config.axes and self.held_until.get(key, -1.0) >= now:
                axes[index] += sign * self.config.speed
        return InputFrame(axes=tuple(max(-1.0, min(1.0, a)) for a in axes), events=frozenset(events))

    def close(self) -> None:
        if self.fd is None:
            return
        if self._saved is not None:
            try:
                termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)
            except termios.error:
                pass
        if self._own_fd:
            os.close(self.fd)
        self.fd, self._saved = None, None
