"""Terminal keyboard input: arrows or WASD for the axes, q/e/z/c the diagonals, f slow/normal speed, space
gripper, m mode, r reset, Esc stop, and i to type a new instruction (Enter sends it, Esc cancels).

Terminals send key presses, never releases; a held key arrives as an auto-repeat stream. A first press is a
nudge: it counts as held for ``hold_s`` (long enough to bridge the terminal's auto-repeat delay) at ``nudge``
of the speed; once repeats arrive (presses closer than ``REPEAT_GAP_S``) the key is held at full speed until
``repeat_hold_s`` after the latest one. Presses of an event key within ``hold_s`` of each other are one press
(a held key), so holding space toggles the gripper once.
A terminal repeats only the last key pressed, so two arrows at once are one arrow here: the diagonal keys are
for that (the operator's page, which sees key releases, takes two arrows at once). Event keys fire once per
press, not per repeat.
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
from lila_core.display import TerminalPrompt

from .keys import decode

#: key -> direction on (axis 0, axis 1)
AXIS_KEYS = {"right": (1.0, 0.0), "d": (1.0, 0.0), "left": (-1.0, 0.0), "a": (-1.0, 0.0),
             "up": (0.0, 1.0), "w": (0.0, 1.0), "down": (0.0, -1.0), "s": (0.0, -1.0),
             "q": (-1.0, 1.0), "e": (1.0, 1.0), "z": (-1.0, -1.0), "c": (1.0, -1.0)}
DIAGONALS = {"q", "e", "z", "c"}
EVENT_KEYS = {"space": "gripper", "m": "mode", "r": "reset", "esc": "stop"}
#: toggles the speed between normal and slow; each change is an event (``speed:slow``, ``speed:normal``) that
#: the session logs and the status line shows
SPEED_KEY = "f"
#: two arrivals of a key closer than this are its terminal's auto-repeat (typically every 30-50 ms)
REPEAT_GAP_S = 0.1


class KeyboardConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    device: str | None = Field(None, description="terminal device to read (default: this terminal's stdin)")
    axes: int = Field(2, ge=1, le=2, description="number of axes to report (1 uses left/right only)")
    speed: float = Field(1.0, gt=0, le=1, description="axis value while a key is held")
    slow: float = Field(0.35, gt=0, le=1, description="the speed key (f) multiplies the speed by this")
    nudge: float = Field(0.4, gt=0, le=1, description="a first press (a tap) moves at this fraction of the speed")
    hold_s: float = Field(0.5, gt=0, le=2, description="a first press counts as held this long")
    repeat_hold_s: float = Field(0.12, gt=0, le=1, description="held this long after each auto-repeat")


class KeyboardInput(InputDevice):
    #: the session's console stays off: this device reads the terminal, instructions included
    reads_terminal = True
    #: what ends its input (the terminal closed, stdin at its end) cannot be plugged back in
    reconnect = "its terminal closed: end the session (Ctrl-C) and start it again at a terminal"
    #: a terminal shows no arm: on a robot with no window of its own the session opens the operator's page
    default_display = "web"

    def controls(self) -> list[str]:
        move = "left/right (a/d)" if self.config.axes == 1 else "arrows or w/a/s/d, q/e/z/c diagonals"
        return [f"keys: {move} move (hold to keep moving, tap to nudge) | f slow/normal | space gripper | m mode | "
                "r reset | Esc STOP | i type an instruction"]

    def __init__(self, config: KeyboardConfig):
        self.config = config
        self.context = None
        self.typing: str | None = None  # the instruction being typed, or None
        self.prompt: TerminalPrompt | None = None  # the status line's, when one shares this terminal
        self.fd: int | None = None
        self._own_fd = False
        self._saved: list | None = None
        self.held_until: dict[str, float] = {}
        self.repeating: set[str] = set()  # keys whose auto-repeat has begun (held at full speed)
        self.pressed_at: dict[str, float] = {}  # when each key last arrived
        self.slow = False
        self.said_speed = False  # the first frame says the speed, so the page and status line show it at once

    def attach(self, context) -> None:  # type: ignore[no-untyped-def]
        self.context = context

    def from_display(self, source: object) -> None:
        """The status line on this terminal: it shows what is typed instead of the status while it is typed."""
        if isinstance(source, TerminalPrompt):
            self.prompt = source

    def _show_typing(self, line: str | None) -> None:
        if self.prompt is not None:
            self.prompt.typing = line

    def _text(self, data: bytes) -> None:
        """Bytes while typing an instruction: Enter sends it, Esc cancels, Backspace deletes."""
        for b in data:
            if b in (0x0A, 0x0D):
                text, self.typing = (self.typing or "").strip(), None
                self._show_typing(None)
                if text and self.context is not None:
                    self.context.submit_instruction(text)
                sys.stderr.write(f"\r\x1b[Kinstruction> {text}\n")
                sys.stderr.flush()
                return
            if b == 0x1B:
                self.typing = None
                self._show_typing(None)
                sys.stderr.write("\r\x1b[Kinstruction: cancelled\n")
                sys.stderr.flush()
                return
            if b in (0x7F, 0x08):
                self.typing = (self.typing or "")[:-1]
            elif 0x20 <= b < 0x7F:
                self.typing = (self.typing or "") + chr(b)
        # the status line shows this while it is set (it would otherwise redraw over what is typed)
        line = f"instruction> {self.typing}  (Enter sends, Esc cancels)"
        self._show_typing(line)
        sys.stderr.write(f"\r\x1b[K{line}")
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
            raise LilaError("keyboard: input is not a terminal; run lila-run in a terminal (SSH works), or use "
                            "--input web (the operator's page in a browser) or --input replay --set input.path=FILE")
        self._saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)  # keys arrive one by one, no echo; Ctrl-C still interrupts
        attrs = termios.tcgetattr(self.fd)
        attrs[3] &= ~termios.ECHO
        termios.tcsetattr(self.fd, termios.TCSANOW, attrs)

    def _drain(self) -> bytes | None:
        fd = self.fd
        assert fd is not None  # read() has checked it
        chunks: list[bytes] = []
        while True:
            ready, _, _ = select.select([fd], [], [], 0)
            if not ready:
                break
            try:
                data = os.read(fd, 1024)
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
            if not (key in AXIS_KEYS or key in EVENT_KEYS or key == SPEED_KEY):
                continue
            held = self.held_until.get(key, -1.0) >= now
            if not held:  # a press, not a held key's repeat: an event key's event, once
                if key in EVENT_KEYS:
                    events.add(EVENT_KEYS[key])
                elif key == SPEED_KEY:
                    self.slow = not self.slow
                    events.add(f"speed:{'slow' if self.slow else 'normal'}")
            # auto-repeat comes every few tens of milliseconds: two presses that close are a held key (full
            # speed); a slower second press, a person's second tap or the repeat's first after its delay, is
            # one more nudge
            repeat = held and now - self.pressed_at.get(key, -1.0) < REPEAT_GAP_S
            if repeat:
                self.repeating.add(key)
            else:
                self.repeating.discard(key)
            self.pressed_at[key] = now
            self.held_until[key] = now + (self.config.repeat_hold_s if repeat else self.config.hold_s)
        if not self.said_speed:
            events.add(f"speed:{'slow' if self.slow else 'normal'}")
            self.said_speed = True
        return InputFrame(axes=self._axes(now), events=frozenset(events))

    def _axes(self, now: float) -> tuple[float, ...]:
        speed = self.config.speed * (self.config.slow if self.slow else 1.0)
        axes = [0.0] * self.config.axes
        for key, direction in AXIS_KEYS.items():
            if self.held_until.get(key, -1.0) < now or (self.config.axes == 1 and key in DIAGONALS):
                continue
            share = 1.0 if key in self.repeating else self.config.nudge
            for index in range(self.config.axes):
                axes[index] += direction[index] * speed * share
        return tuple(max(-1.0, min(1.0, a)) for a in axes)

    def close(self) -> None:
        if self.typing is not None:  # a session that ended mid-instruction: the status line is the terminal's
            self.typing = None
            self._show_typing(None)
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
