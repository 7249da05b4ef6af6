"""Instructions typed during a session: grounded in a background thread, so the loop never waits for them.

The console reads lines from stdin (a terminal or a pipe); a device that reads the terminal itself (the
keyboard) submits what the person types through the session context instead.
"""
from __future__ import annotations

import logging
import queue
import sys
import threading
from collections import deque
from collections.abc import Callable
from typing import TextIO

from .grounding import Grounded, Grounding

log = logging.getLogger("lila.instruction")


def describe(result: Grounded) -> str:
    """What the session shows the person: the retrieved exemplar, its similarity, accepted or refused."""
    if result.accepted:
        return (f"instruction {result.utterance!r} -> {result.exemplar!r} ({result.task}, similarity "
                f"{result.similarity:.2f}): accepted")
    if result.reason:
        return f"instruction {result.utterance!r} refused: {result.reason}"
    nearest = f"nearest {result.exemplar!r}, {result.similarity:.2f}" if result.exemplar else "empty"
    return f"instruction {result.utterance!r} refused ({nearest}): please rephrase"


class InstructionWorker:
    """Grounds instructions one at a time in its own thread. At most ``capacity`` (one) wait behind the one
    being grounded: a newer instruction replaces the oldest waiting one, which is never grounded (the person's
    newest word is the one that counts), so a flood is cut, never queued without end."""

    def __init__(self, grounding: Grounding, capacity: int = 1):
        self.grounding = grounding
        self.capacity = capacity
        self.waiting: deque[str] = deque()
        self.ready = threading.Condition()
        self.closed = False
        self.results: queue.Queue[Grounded] = queue.Queue()
        self.submitted = self.answered = self.dropped = 0
        self.thread = threading.Thread(target=self._run, name="lila-grounding", daemon=True)
        self.thread.start()

    def _next(self) -> str | None:
        with self.ready:
            while not self.waiting and not self.closed:
                self.ready.wait()
            return None if self.closed else self.waiting.popleft()

    def _run(self) -> None:
        while (text := self._next()) is not None:
            try:
                self.results.put(self.grounding.understand(text))
            except Exception as exc:  # a failing grounding refuses, it never stops the session
                log.warning("grounding %r failed: %s", text, exc)
                self.results.put(Grounded(text, None, None, None, 0.0, False))

    def submit(self, text: str) -> str | None:
        """Queue ``text``; returns the waiting instruction it pushed out (never grounded), if any."""
        with self.ready:
            dropped = None
            if len(self.waiting) >= self.capacity:
                dropped = self.waiting.popleft()
                self.dropped += 1
            else:
                self.submitted += 1
            self.waiting.append(text)
            self.ready.notify()
        return dropped

    def poll(self, wait: bool = False) -> Grounded | None:
        """The newest finished result, if any (older ones are superseded). With ``wait`` (simulated time, where
        grounding takes no session time), every instruction submitted so far is answered first, so a fast
        session gets its answers at the same step on every run."""
        latest = None
        while True:
            try:
                latest = self.results.get(timeout=60) if wait and self.answered < self.submitted else \
                    self.results.get_nowait()
                self.answered += 1
            except queue.Empty:
                return latest

    def close(self) -> None:
        with self.ready:
            self.closed = True
            self.ready.notify()


class Console:
    """Reads instructions, one per line, from stdin in a background thread."""

    def __init__(self, submit: Callable[[str], None], stream: TextIO | None = None) -> None:
        self.submit, self.stream = submit, stream or sys.stdin
        self.thread = threading.Thread(target=self._run, name="lila-console", daemon=True)

    def start(self) -> None:
        log.info("type an instruction and press Enter at any time")
        self.thread.start()

    def _run(self) -> None:
        try:
            for line in self.stream:
                if line.strip():
                    self.submit(line.strip())
        except (OSError, ValueError):
            pass
