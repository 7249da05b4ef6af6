"""Displays: what watches a session and talks back to it (the terminal status line, the operator's web page, a
third party's own screen).

A display receives every step's record, camera frames at the rate it asks for, and the session's events, each
on its own thread, so nothing it does runs inside the control step's deadline: the loop only hands records over
(and renders a frame in the period's slack when one is due). A display acts on the session only through its
:class:`DisplaySession`: it submits instructions and the core events (``stop``, ``reset``, ``gripper``, ``mode``,
``enable``), which the loop applies at its next step like a device's, but for two: a display's ``enable`` is
ignored (the dead-man switch is the input device's) and its ``reset`` is refused on a robot that cannot teleport
(a real arm is recovered and homed by the person at it).
"""
from __future__ import annotations

import logging
import threading
import time
from abc import ABC, abstractmethod
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from .grounding import Grounded
from .inputs import CORE_EVENTS, InputDevice
from .observer import Observer
from .pictures import open_renderer, render
from .session import jsonable

log = logging.getLogger("lila.display")

#: what a person is told when safety holds the arm, by safety event (every display says the same)
HOLDS = {"stop": "stopped (STOP): press reset to go on", "nonfinite": "stopped: a non-finite value; press reset",
         "stale_input": "holding: no fresh input from the device", "input_disconnected": "the input device is "
         f"disconnected: {InputDevice.reconnect}", "controller_fault": "holding: the controller failed this step",
         "not_enabled": "holding: press the enable (dead-man) button to move",
         "kinematics_fault": "holding: the arm's kinematics failed this step",
         "robot_fault": "stopped by the robot (its error is in the log): press reset to recover"}

#: a closed gripper narrower than this (m) holds nothing: its fingers met
EMPTY_WIDTH = 0.003
#: what a person is told when the controller has no modes and they asked for the next one
NO_MODES = "this controller has no modes: the mode key does nothing here"
#: what a person is told when a joint reaches its limit (the filter stops it at the margin)
AT_LIMIT = "at its limit: the arm goes no further that way; move it back the way it came"


def completed(task: str, advise: bool = True) -> str:
    """What the person is told when the task scores complete (the terminal's log line, a display's notice), with
    what they may do next unless ``advise`` is False: the session ends on completion, or runs in simulated time,
    where nobody at it chooses (a demonstration, a study's episode)."""
    if not advise:
        return f"task complete: {task}"
    return (f"task complete: {task}; reset to try it again, give a new instruction, or end the session "
            "(Ctrl-C)")


#: what a person is told when the gripper closed on nothing
MISSED = "the gripper closed on nothing: open it and try again"


def speed_of(event: str) -> str | None:
    """The speed a device set with this event (``speed:NAME``, e.g. the keyboard's f: slow, normal), else None."""
    return event.split(":", 1)[1] if event.startswith("speed:") else None


class GraspCheck:
    """Says once per closing when the gripper closed on nothing: a person at a screen cannot see that a grasp
    missed (the fingers meet behind the object). Needs the record's ``gripper_width``, and a robot that reports
    widths (an open width seen above 1 cm): a backend without a measured width never triggers it."""

    def __init__(self, settle_s: float = 1.0):
        self.settle_s = settle_s
        self.measures = False
        self.closed_at: float | None = None
        self.said = False

    def step(self, record: dict[str, Any]) -> str | None:
        width = record.get("gripper_width")
        if width is None:
            return None
        self.measures = self.measures or width > 0.01
        if not record["gripper"]:
            self.closed_at, self.said = None, False
            return None
        if self.closed_at is None:
            self.closed_at = record["t"]
        if (self.measures and not self.said and record["t"] - self.closed_at >= self.settle_s
                and width < EMPTY_WIDTH):
            self.said = True
            return MISSED
        return None


_STOP = "\0stop"  # the worker's end of queue (not an event name a session can send)

#: the longest instruction a display may submit
MAX_INSTRUCTION = 300


class TerminalPrompt:
    """The terminal's one rewritten line, shared: the display that rewrites a status line on the terminal
    (``Display.status_line``) hands one to the device that reads that terminal (``InputDevice.reads_terminal``,
    through ``from_display``); the device sets ``typing`` (the instruction a person is typing, as it should be
    shown) while they type, and the display shows that instead of its status until it is None again."""

    def __init__(self) -> None:
        self.typing: str | None = None


#: why a session ended (``summary.json``'s ``ended_by``), in a person's words
ENDINGS = {"complete": "the task is done", "duration": "its time is up", "steps": "its steps are done",
           "done": "the controller is done", "interrupted": "Ctrl-C", "error": "an error"}


def holds(safety_events: list[str], reconnect: str | None = None) -> list[str]:
    """Why safety holds the arm this step, in a person's words (empty when nothing holds it); ``reconnect``: what
    connects the session's device again (``DisplaySession.reconnect``; default: plug it back in)."""
    return [f"the input device is disconnected: {reconnect}" if e == "input_disconnected" and reconnect else HOLDS[e]
            for e in safety_events if e in HOLDS]


def ending(ended_by: str | None) -> str:
    """What a display says during the session's final ramp to rest: why it ended, never a STOP nobody pressed
    (the ramp holds the arm like a STOP, and its records carry the filter's ``stop``)."""
    return f"session over ({ENDINGS.get(ended_by or '', ended_by or 'ended')}): the arm comes to rest"


def grounded_info(result: Grounded) -> dict[str, Any]:
    """A grounding's answer as the ``grounded`` event carries it: exemplar, task, similarity, accepted, why it
    was refused before retrieval (``reason``, ``kind``: a question, a negation, STOP), and the top alternatives
    (exemplar, task, similarity) a display may offer as "did you mean ...?"."""
    return {"utterance": result.utterance, "exemplar": result.exemplar, "task": result.task,
            "similarity": float(result.similarity), "accepted": bool(result.accepted), "reason": result.reason,
            "kind": result.kind,
            "alternatives": [{"exemplar": e, "task": t, "similarity": float(s)} for e, t, s in result.alternatives[:4]]}


@dataclass(frozen=True)
class JointRange:
    """Where the safety filter stops a joint short of its limit (what "at its limit" means to a display)."""

    q_min: tuple[float, ...]
    q_max: tuple[float, ...]
    margin: float


class DisplaySession:
    """What a display may know of the session, and the only ways it may act on it."""

    def __init__(self, loop, controls: list[str]):  # type: ignore[no-untyped-def]
        self._loop = loop
        #: what each key or button of the input device does
        self.controls = list(controls)
        scene = loop.scene
        #: the scene's tasks (empty without a scene)
        self.tasks: list[str] = list(scene.tasks) if scene is not None else []
        self.control_hz = float(loop.options.control_hz)
        self.has_grounding = loop.grounding is not None
        #: what the person does to connect the input device again (``InputDevice.reconnect``)
        self.reconnect = str(loop.device.reconnect)
        #: the dead-man switch must be held on the input device (``safety.require_enable``): a display with a
        #: pad of its own shows its hold-to-move control
        self.require_enable = bool(loop.options.safety.require_enable)
        limits = loop.robot.limits()
        self.joints = JointRange(tuple(map(float, limits.q_min)), tuple(map(float, limits.q_max)),
                                 float(loop.options.safety.joint_limit_margin))

    @property
    def ended_by(self) -> str | None:
        """Why the session ends (as ``summary.json`` will say), once its final ramp to rest has begun."""
        return self._loop.ended_by

    def submit_instruction(self, text: object) -> None:
        """Ground ``text`` in the background; the answer arrives as a ``grounded`` event. Raises ValueError
        for anything but a non-empty string of at most :data:`MAX_INSTRUCTION` characters."""
        if not isinstance(text, str) or not text.strip() or len(text) > MAX_INSTRUCTION:
            raise ValueError(f"an instruction is a non-empty text of at most {MAX_INSTRUCTION} characters")
        self._loop.submit_instruction(text.strip())

    def send_event(self, name: str) -> None:
        """A core event (``stop``, ``reset``, ``gripper``, ``mode``, ``enable``), applied at the next step;
        ``stop`` latches until ``reset``. A display's ``enable`` is ignored, and its ``reset`` refused on a real
        arm (see the module's docstring). Raises ValueError for any other name."""
        if name not in CORE_EVENTS:
            raise ValueError(f"unknown event {name!r}; a display may send {', '.join(sorted(CORE_EVENTS))}")
        self._loop.post_event(name)


class Display(ABC):
    """Watches a session and may talk back. Every method is called on the display's own thread, in order;
    an exception is logged and the session goes on."""

    #: camera frames per second this display wants (0: none); frames are rendered only when the robot can
    frame_hz: float = 0.0
    #: the frames' size, as a fraction of the robot's camera size
    frame_scale: float = 0.5
    #: True when the person types instructions here, so the session does not ask for one on the terminal
    takes_instructions: bool = False
    #: True: the person's status line at the terminal (the built-in ``terminal``): a real-time session at a terminal
    #: shows it by default, also beside the display the setup chose (read before it is built)
    status_line: bool = False
    #: True: it shows the person the arm's camera (the operator's page): a session whose robot has no window of its
    #: own names it (``--ui NAME``) when it is not shown
    shows_arm: bool = False

    def start(self, session: DisplaySession) -> None:
        """Called once before the first step, on the session's thread: a display that serves something binds
        here, and raises :class:`lila_core.LilaError` with a clear message when it cannot."""

    @abstractmethod
    def step(self, record: dict[str, Any]) -> None:
        """Every step's record (the ``steps.jsonl`` fields, JSON-ready) plus ``progress``: the scene's subtasks
        achieved so far. A display that falls behind is given the newest records and told how many it missed."""

    def frame(self, image: np.ndarray, t: float) -> None:
        """A camera frame (H×W×3 uint8) at session time ``t``, about ``frame_hz`` times a second."""

    def event(self, name: str, info: dict[str, Any]) -> None:
        """A session event: ``started`` (tasks, controls), ``grounded`` (see :func:`grounded_info`),
        ``warning`` (message), ``ended`` (the summary)."""

    def close(self) -> None:
        """The session is over; release what ``start`` acquired. Called once, also after errors."""

    def for_device(self) -> Any:
        """What an input device whose frames come from this display (its ``needs_display`` names it), or, from
        the ``status_line`` display, the device that reads the same terminal, is handed once the display started,
        before the device opens (``InputDevice.from_display``); None: nothing."""
        return None


class _Worker:
    """One display's thread and its bounded, ordered queue: when the display falls behind, its oldest record
    or frame gives way (events are kept), and the next record says how many records it missed."""

    def __init__(self, name: str, display: Display, size: int = 64):
        self.name, self.display, self.size = name, display, size
        self.pending: deque[tuple[str, Any]] = deque()
        self.ready = threading.Condition()
        self.dropped = 0
        self.failures = 0
        self.thread = threading.Thread(target=self._run, name=f"lila-display-{name}", daemon=True)

    def put(self, kind: str, payload: Any) -> None:
        with self.ready:
            if len(self.pending) >= self.size:
                self._make_room()
            self.pending.append((kind, payload))
            self.ready.notify()

    def _make_room(self) -> None:
        for i, (kind, _) in enumerate(self.pending):
            if kind in ("step", "frame"):
                del self.pending[i]
                self.dropped += kind == "step"
                return
        self.pending.popleft()  # nothing but events: the oldest goes

    def _next(self) -> tuple[str, Any]:
        with self.ready:
            while not self.pending:
                self.ready.wait()
            return self.pending.popleft()

    def _run(self) -> None:
        while (item := self._next())[0] != _STOP:
            kind, payload = item
            try:
                if kind == "step":
                    record = jsonable(payload)
                    if self.dropped:
                        record["missed"], self.dropped = self.dropped, 0
                    self.display.step(record)
                elif kind == "frame":
                    self.display.frame(*payload)
                else:
                    self.display.event(kind, jsonable(payload))
            except Exception as exc:  # a display's failure is its own: log it, keep the session going
                self.failures += 1
                if self.failures <= 3:
                    log.warning("display %r failed on %s: %s: %s", self.name, kind, type(exc).__name__, exc)

    def stop(self, timeout: float) -> None:
        with self.ready:
            self.pending.append((_STOP, None))
            self.ready.notify()
        self.thread.join(timeout)


class DisplayHub(Observer):
    """The loop's one observer for every display: hands each one the newest record, events and frames."""

    def __init__(self, loop, displays: dict[str, Display], controls: list[str]):  # type: ignore[no-untyped-def]
        self.loop = loop
        self.workers = [_Worker(name, d) for name, d in displays.items()]
        self.session = DisplaySession(loop, controls)
        self.frame_hz = max((float(d.frame_hz) for d in displays.values()), default=0.0)
        self.renderer = None  # the robot's off-thread camera, when it has one (see RobotBackend.renderer)
        self.draws_here = False  # otherwise its synchronous render, in the period's slack
        if self.frame_hz > 0:
            self.renderer = open_renderer(loop.robot, "frames")
            self.draws_here = self.renderer is None and loop.robot.render is not None
        self.scale = max((d.frame_scale for d in displays.values() if d.frame_hz > 0), default=0.5)
        self.next_frame = 0.0
        self.grounded: Grounded | None = None
        self.warnings_seen = 0
        self.complete_said = False  # the task's completion was said (once per attempt: a reset scores afresh)
        self.render_failed = False
        self.opened = False

    def open(self) -> None:
        """Start every display and tell it ``started``, on this thread and before the loop runs: a page that
        cannot bind stops the session cleanly, and a banner comes before any prompt."""
        started: list[_Worker] = []
        info = {"tasks": self.session.tasks, "controls": self.session.controls, "control_hz": self.session.control_hz}
        try:
            for w in self.workers:
                w.display.start(self.session)
                started.append(w)
                w.display.event("started", info)
        except BaseException:
            for w in started:
                self._close(w)
            raise
        for w in self.workers:
            w.thread.start()
        self.opened = True

    def notify(self, message: str) -> None:
        """A ``notice`` event for every display: the session's current state in a sentence (loading the
        language model, then ready; what a reset did). Each notice replaces the one before it: a page that
        opens later is shown the newest only. (The loop's own warnings are ``warning`` events.)"""
        self._broadcast("notice", {"message": message})

    def begin(self) -> None:
        """Before the control schedule starts (the loop calls it): the first frame, so a renderer that starts
        a process does it outside the session's time."""
        if self.renderer is not None and self.renderer.request(self.scale):
            self.next_frame = 1.0 / self.frame_hz

    def _broadcast(self, kind: str, payload: Any) -> None:
        for w in self.workers:
            w.put(kind, payload)

    def __call__(self, now: float) -> None:
        loop = self.loop
        if loop.grounded is not self.grounded:
            self.grounded = loop.grounded
            if self.grounded is not None:
                self._broadcast("grounded", grounded_info(self.grounded))
        complete = bool(loop.achieved.get("complete"))
        if complete and not self.complete_said and loop.task is not None:
            self.notify(completed(loop.task, advise=loop.options.someone_chooses))
        self.complete_said = complete
        while self.warnings_seen < len(loop.warnings):
            self._broadcast("warning", {"message": loop.warnings[self.warnings_seen]})
            self.warnings_seen += 1
        record = loop.last_record
        if record is not None:
            self._broadcast("step", {**record, "progress": dict(loop.achieved)})
        if self.renderer is not None:
            image = self.renderer.take()
            if image is not None:
                self._frames(image, now)
            if now + 1e-9 >= self.next_frame and self.renderer.request(self.scale):
                self.next_frame = now + 1.0 / self.frame_hz
        elif self.draws_here and not self.render_failed and now + 1e-9 >= self.next_frame:
            self._render(now)

    def _render(self, now: float) -> None:
        """A frame drawn here, on the loop's thread: a slow renderer gets fewer frames (at most a tenth of the
        time goes to drawing), so the loop keeps its rate."""
        t0 = time.perf_counter()
        try:
            image = render(self.loop.robot, self.scale)
        except Exception as exc:
            self.render_failed = True
            log.warning("no camera frames for the displays: %s", exc)
            return
        took = time.perf_counter() - t0
        self.next_frame = now + max(1.0 / self.frame_hz, 10 * took)
        if image is not None:
            self._frames(image, now)

    def _frames(self, image: np.ndarray, now: float) -> None:
        for w in self.workers:
            if w.display.frame_hz > 0:
                w.put("frame", (image, now))

    def finish(self, summary: dict[str, Any] | None, timeout: float = 2.0) -> None:
        """Tell every display the session ended, let it drain, and close it."""
        if not self.opened:
            return
        self.opened = False
        if summary is not None:
            self._broadcast("ended", summary)
        deadline = time.perf_counter() + timeout
        for w in self.workers:
            w.stop(max(0.05, deadline - time.perf_counter()))
            self._close(w)
        if self.renderer is not None:
            try:
                self.renderer.close()
            except Exception as exc:
                log.warning("the robot's renderer failed to close: %s", exc)

    def _close(self, w: _Worker) -> None:
        try:
            w.display.close()
        except Exception as exc:
            log.warning("display %r failed to close: %s", w.name, exc)

