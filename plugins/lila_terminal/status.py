"""The person's view of a session in the terminal: a key banner at the start, a live status line, and one line
for every change that matters (mode, gripper, stop, reset, and why safety holds the arm; the loop itself says
what each instruction was understood as).

A display: it gets every step's record on its own thread, writes to stderr only, and rewrites its status line
in place when stderr is a terminal; otherwise only the change lines are written.
"""
from __future__ import annotations

import sys
import time
from collections import deque
from typing import TextIO

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from lila_core import Display, DisplaySession
from lila_core.display import AT_LIMIT, HOLDS, NO_MODES, GraspCheck, TerminalPrompt, ending, holds, speed_of

#: the status line's rate is measured over this many of the latest steps (not since the session began, which
#: counts the loading and the practice before the first step)
RATE_STEPS = 40
#: a joint's limit message is not said again within this many seconds (session time): an arm pressed against a
#: limit flickers in and out of it step by step, and the same line every few steps buried the others
LIMIT_REPEAT_S = 5.0


class TerminalConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    every_s: float = Field(0.25, gt=0, le=10, description="seconds between redraws of the live status line")


class StatusLine(Display):
    status_line = True

    def __init__(self, config: TerminalConfig | None = None, stream: TextIO | None = None):
        self.stream = stream or sys.stderr
        self.live = bool(getattr(self.stream, "isatty", lambda: False)())
        self.every_s = (config or TerminalConfig()).every_s
        self.last_draw = 0.0
        self.seen: dict[str, object] = {}
        self.holding: set[str] = set()
        self.q_lo = self.q_hi = None
        self.session: DisplaySession | None = None
        self.said = "no instruction yet"
        self.recent: deque[float] = deque(maxlen=RATE_STEPS)  # when the last steps arrived
        self.shown: str | None = None  # the typed line last drawn in place of the status
        self.speed: str | None = None  # the device's speed setting, once it said one (``speed:NAME`` events)
        self.grasp = GraspCheck()
        self.limit_said: dict[str, float] = {}  # each joint-limit message, when (session time) it was last said
        self.prompt = TerminalPrompt()  # what the device reading this terminal is typing (for_device)

    def for_device(self) -> TerminalPrompt:
        """The line this display shares with a device that reads the same terminal (the keyboard)."""
        return self.prompt

    def start(self, session: DisplaySession) -> None:
        self.session = session
        j = session.joints
        margin = j.margin + 0.02
        self.q_lo, self.q_hi = np.asarray(j.q_min) + margin, np.asarray(j.q_max) - margin

    def event(self, name: str, info: dict) -> None:
        if name == "started":
            for line in info.get("controls", []):
                self._say(line)
        elif name == "ended" and info.get("started") and "ending" not in self.holding:  # at rest: no ramp said it
            self.holding = {"ending"}
            self._say(ending(info.get("ended_by")))
        elif name == "grounded":
            self.said = f"{info['exemplar']!r} {info['similarity']:.2f}" if info["accepted"] else "no instruction yet"

    def _say(self, text: str) -> None:
        self.stream.write(("\r\033[K" if self.live else "") + text + "\n")
        self.stream.flush()

    def _changed(self, key: str, value: object) -> bool:
        old = self.seen.get(key, value)
        self.seen[key] = value
        return old != value

    def step(self, record: dict) -> None:
        if self._changed("mode", record["mode"]):
            self._say(f"mode: {record['mode']}")
        if self._changed("gripper", record["gripper"]):
            self._say(f"gripper: {'closed' if record['gripper'] else 'open'}")
        if (missed := self.grasp.step(record)) is not None:
            self._say(missed)
        for event in record["events"]:
            if event == "mode" and record["mode"] is None:
                self._say(NO_MODES)
            elif (speed := speed_of(str(event))) is not None:  # a device's speed setting (the keyboard's f)
                self.speed = speed
                self._say(f"speed: {self.speed}")
        self._holds(record)
        wall = time.perf_counter()
        self.recent.append(wall)
        typing = self.prompt.typing
        due = wall - self.last_draw >= self.every_s  # (a log line may have cleared the line since)
        if self.live and typing is not None and (due or typing != self.shown):
            self.last_draw = wall  # a person typing at this terminal: their line, not the status
            self.stream.write("\r\033[K" + typing)
            self.stream.flush()
        elif self.live and typing is None and due:
            self.last_draw = wall
            self.stream.write("\r\033[K" + self.line(record, wall) + "\r")
            self.stream.flush()
        self.shown = typing

    def _holds(self, record: dict) -> None:
        if record.get("ramp"):  # the session's end: say why, once, never a STOP nobody pressed
            if "ending" not in self.holding:
                self._say(ending(self.session.ended_by if self.session else None))
            self.holding = {"ending"}
            return
        events = set(record["safety"])
        if "joint_limit" in events:
            events.discard("joint_limit")
            events.add(f"joint_limit:{','.join(str(j + 1) for j in self._at_limit(record))}")
        for event in sorted(events - self.holding):
            if event.startswith("joint_limit:"):
                t = float(record.get("t", 0.0))
                if t - self.limit_said.get(event, -LIMIT_REPEAT_S) >= LIMIT_REPEAT_S:
                    self.limit_said[event] = t
                    joints = event.split(":", 1)[1]
                    self._say(f"joint {joints} {AT_LIMIT}" if joints else f"a joint is {AT_LIMIT}")
            elif event in HOLDS:
                self._say(holds([event], self.session.reconnect if self.session else None)[0])
        self.holding = events

    def _at_limit(self, record: dict) -> list[int]:
        """The joints at the filter's stop; while it only brakes one short of it, the joint the command drives
        nearest a stop (the same joint is then named when it gets there: one approach is one message, not two)."""
        if self.q_lo is None:
            return []
        q = np.asarray(record["q"], dtype=float)
        at = [int(j) for j in np.flatnonzero((q <= self.q_lo) | (q >= self.q_hi))]
        if at or record.get("cmd") is None:
            return at
        v = np.asarray(record["cmd"], dtype=float)
        room = np.where(v > 0, self.q_hi - q, np.where(v < 0, q - self.q_lo, np.inf))  # toward the stop it drives
        return [int(np.argmin(room))] if np.isfinite(room).any() else []

    def line(self, record: dict, wall: float) -> str:
        progress = " ".join(f"{k} {'✓' if v else '·'}" for k, v in record.get("progress", {}).items()) or "-"
        span = self.recent[-1] - self.recent[0] if len(self.recent) > 1 else 0.0
        # over the last steps: never from a zero, and not shown until there are some
        rate = f"{(len(self.recent) - 1) / span:4.1f} Hz" if len(self.recent) >= 5 and span > 0 else "  -- Hz"
        mode = f" | mode {record['mode']}" if record["mode"] else ""
        speed = f" | speed {self.speed}" if self.speed else ""
        said = self.said
        if self.session is not None and not self.session.has_grounding:  # no instruction is read: the task is set
            said = f"task {record['task']}" if record.get("task") else "no task"
        return (f"{record['t']:6.1f} s | {said}{mode}{speed} | gripper "
                f"{'closed' if record['gripper'] else 'open'} | {progress} | {rate}")

    def close(self) -> None:
        if self.live:
            self.stream.write("\r\033[K")
            self.stream.flush()
