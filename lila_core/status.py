"""The person's view of a session in the terminal: a key banner at the start, a live status line, and one line
for every change that matters (mode, gripper, stop, reset, and why safety holds the arm; the loop itself says
what each instruction was understood as).

It watches the loop after each step (an observer), writes to stderr only, and rewrites its status line in place
when stderr is a terminal; otherwise only the change lines are written.
"""
from __future__ import annotations

import sys
import time
from typing import TextIO

import numpy as np

#: what a person is told when safety holds the arm, by safety event
HOLDS = {"stop": "stopped (STOP): press reset to go on", "nonfinite": "stopped: a non-finite value; press reset",
         "stale_input": "holding: no fresh input from the device", "input_disconnected": "the input device is "
         "disconnected: plug it back in", "controller_fault": "holding: the controller failed this step",
         "not_enabled": "holding: press the enable (dead-man) button to move"}


class StatusLine:
    def __init__(self, loop, stream: TextIO | None = None, every_s: float = 0.25):  # type: ignore[no-untyped-def]
        self.loop = loop
        self.stream = stream or sys.stderr
        self.live = bool(getattr(self.stream, "isatty", lambda: False)())
        self.every_s = every_s
        self.last_draw = 0.0
        self.seen: dict[str, object] = {}
        self.holding: set[str] = set()
        self.q_lo = self.q_hi = None
        self.wall = time.perf_counter()
        self.steps = 0

    def banner(self, lines: list[str]) -> None:
        for line in lines:
            self._say(line)

    def _say(self, text: str) -> None:
        self.stream.write(("\r\033[K" if self.live else "") + text + "\n")
        self.stream.flush()

    def _changed(self, key: str, value: object) -> bool:
        old = self.seen.get(key, value)
        self.seen[key] = value
        return old != value

    def __call__(self, now: float) -> None:
        record = self.loop.last_record
        if record is None:
            return
        if self._changed("mode", record["mode"]):
            self._say(f"mode: {record['mode']}")
        if self._changed("gripper", record["gripper"]):
            self._say(f"gripper: {'closed' if record['gripper'] else 'open'}")
        if "reset" in record["events"]:
            self._say("reset: back to the home pose")
        self._holds(record)
        self.steps += 1
        wall = time.perf_counter()
        if self.live and wall - self.last_draw >= self.every_s:
            self.last_draw = wall
            self.stream.write("\r\033[K" + self.line(now, wall) + "\r")
            self.stream.flush()

    def _holds(self, record: dict) -> None:
        events = set(record["safety"])
        if "joint_limit" in events:
            events.discard("joint_limit")
            events.add(f"joint_limit:{','.join(str(j + 1) for j in self._at_limit(record['q']))}")
        for event in sorted(events - self.holding):
            if event.startswith("joint_limit:"):
                joints = event.split(":", 1)[1]
                self._say(f"joint {joints} at its limit: move away" if joints else "a joint is at its limit")
            elif event in HOLDS:
                self._say(HOLDS[event])
        self.holding = events

    def _at_limit(self, q) -> list[int]:  # type: ignore[no-untyped-def]
        if self.q_lo is None:
            limits = self.loop.robot.limits()
            margin = self.loop.options.safety.joint_limit_margin + 0.02
            self.q_lo, self.q_hi = np.asarray(limits.q_min) + margin, np.asarray(limits.q_max) - margin
        q = np.asarray(q, dtype=float)
        return [int(j) for j in np.flatnonzero((q <= self.q_lo) | (q >= self.q_hi))]

    def line(self, now: float, wall: float) -> str:
        loop, record = self.loop, self.loop.last_record
        g = loop.grounded
        said = f"{g.exemplar!r} {g.similarity:.2f}" if g is not None and g.accepted else "no instruction yet"
        progress = " ".join(f"{k} {'✓' if v else '·'}" for k, v in loop.achieved.items()) or "-"
        hz = self.steps / max(wall - self.wall, 1e-9)
        mode = f" | mode {record['mode']}" if record["mode"] else ""
        return (f"{now:6.1f} s | {said}{mode} | gripper {'closed' if record['gripper'] else 'open'} | {progress} | "
                f"{hz:4.1f} Hz")

    def finish(self) -> None:
        if self.live:
            self.stream.write("\r\033[K")
            self.stream.flush()
