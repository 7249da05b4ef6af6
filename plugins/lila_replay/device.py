"""Replays ``{"t": s, "axes": [...], "events": [...]}`` lines when the loop clock reaches ``t``; a line may also
carry ``"instruction": "text"``, typed into the session at that moment (as a person at the console would).

A gap between lines is a silence (no frames, so the loop's stale-input stop applies). A malformed line or value
is logged with its line number and counts as no input; it never raises out of ``read``. Non-finite axis values
are passed on as they are, so the safety filter sees what a faulty device would send. A session's
``steps.jsonl`` replays as it was played: its steps without a frame are silences (the buttons pressed on them,
the page's, pressed again), and an instruction is typed where it changed (the first record's is the session's:
give it with ``--instruction``).
"""
from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict, Field, FilePath

import lila_core
from lila_core import InputDevice, InputFrame, LilaError

log = logging.getLogger("lila.replay")


class ReplayConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    path: FilePath = Field(description="the JSON-lines trace")
    loop: bool = Field(False, description="start again from the first line after the last")
    speed: float = Field(1.0, gt=0, le=100, description="playback speed factor")


@dataclass(frozen=True)
class Line:
    t: float
    frame: InputFrame | None  # None: a malformed line, or a session's step without a frame: no input
    instruction: str | None = None
    pressed: tuple[str, ...] = ()  # a session's step without a frame: the buttons pressed then (the page's)


def _number(value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{value!r} is not a number")
    return float(value)


def parse_line(text: str) -> tuple[float, InputFrame]:
    """One trace line's time and frame; raises ValueError naming what is wrong."""
    obj = json.loads(text)
    if not isinstance(obj, dict):
        raise ValueError("not a JSON object")
    t = _number(obj.get("t"))
    if not math.isfinite(t):
        raise ValueError(f"t is {t}")
    axes = obj.get("axes", [])
    if not isinstance(axes, list):
        raise ValueError("axes is not a list")
    events = obj.get("events", [])
    if not isinstance(events, list) or not all(isinstance(e, str) for e in events):
        raise ValueError("events is not a list of names")
    return t, InputFrame(axes=tuple(_number(a) for a in axes), events=frozenset(events))


class ReplayInput(InputDevice):
    def __init__(self, config: ReplayConfig):
        self.config = config
        self.lines: list[Line] = []
        self.index = 0
        self.offset = 0.0
        self.malformed = 0
        self.ended = False
        self.start: float | None = None  # the session time of the first read
        self.view = None  # the session's view, to type the trace's instructions into

    def attach(self, view) -> None:  # type: ignore[no-untyped-def]
        self.view = view

    def _say(self, text: str) -> None:
        if self.view is None:
            log.warning("replay: an instruction in the trace, but no session to type it into: %r", text)
            return
        self.view.submit_instruction(text)

    def _press(self, name: str) -> None:
        if self.view is None:
            log.warning("replay: a button pressed in the trace, but no session to press it in: %r", name)
            return
        self.view.press(name)

    def open(self) -> None:
        """Read the trace (once: a session may open its device twice, see InputDevice); it plays from the first
        ``read``, the session's first step."""
        if not self.lines:
            self._load()
        self.index, self.offset, self.start = 0, 0.0, None
        self.ended = False  # the trace's end said (a person sees "no fresh input" next and should know why)

    def _load(self) -> None:
        try:
            raw = self.config.path.read_text(encoding="utf-8", errors="replace").splitlines()
        except OSError as exc:
            raise LilaError(f"replay: cannot read {self.config.path}: {exc.strerror}") from None
        last_t = -math.inf
        first_step, current = True, None  # a session's steps.jsonl: the instruction its records carried so far
        for number, text in enumerate(raw, 1):
            if not text.strip():
                continue
            try:
                obj = json.loads(text)
                said = obj.get("instruction") if isinstance(obj, dict) else None
                if isinstance(obj, dict) and "q" in obj:  # a step of a session (steps.jsonl), replayed as typed
                    # its instruction is typed where it changed; the first is the session's own (--instruction)
                    said, current = (None if first_step or said == current else said), said
                    first_step = False
                    if obj.get("axes") is None:  # no frame that step: a silence, but what was typed or pressed
                        t = _number(obj.get("t"))
                        events = obj.get("events") or []
                        if not isinstance(events, list) or not all(isinstance(e, str) for e in events):
                            raise ValueError("events is not a list of names")
                        pressed = tuple(e for e in events if e in lila_core.CORE_EVENTS)
                        if said is not None or pressed:
                            last_t = t
                            self.lines.append(Line(t, None, said, pressed))
                        continue
                t, frame = parse_line(text)
                if said is not None and not (isinstance(said, str) and said.strip()):
                    raise ValueError("instruction is not a text")
                last_t = t
                self.lines.append(Line(t, frame, said))
            except (ValueError, TypeError) as exc:
                self.malformed += 1
                log.warning("%s:%d: malformed line, replayed as no input: %s", self.config.path.name, number, exc)
                self.lines.append(Line(last_t if math.isfinite(last_t) else 0.0, None))

    def read(self) -> InputFrame | None:
        if not self.lines:
            return None
        if self.start is None:
            self.start = lila_core.now()
        now = (lila_core.now() - self.start) * self.config.speed - self.offset
        due: list[InputFrame | None] = []
        while self.index < len(self.lines) and self.lines[self.index].t <= now + 1e-9:
            line = self.lines[self.index]
            due.append(line.frame)
            if line.instruction is not None:
                self._say(line.instruction)
            for name in line.pressed:
                self._press(name)
            self.index += 1
            if self.index == len(self.lines) and self.config.loop:
                self.index = 0
                self.offset += self.lines[-1].t + 1e-3
                break
        if self.index == len(self.lines) and not self.ended:
            self.ended = True
            log.info("the trace ended at %.2f s; no input after it, so the arm is held",
                     self.lines[-1].t)
        frames = [f for f in due if f is not None]
        if not frames:
            return None
        # several lines in one control period: the newest axes, and no event lost
        events = frozenset().union(*(f.events for f in frames))
        return InputFrame(axes=frames[-1].axes, events=events)
