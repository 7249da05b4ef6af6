"""The one control loop: input -> controller -> safety -> robot -> log, at a fixed rate.

Nothing here knows which plugins it drives. In real time it sleeps to the next tick, measures its own period and
warns once when it falls behind; with ``fast`` it steps simulated time as fast as the machine allows.
"""
from __future__ import annotations

import logging
import math
import secrets
import signal
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from . import clock as clock_mod
from .controller import Controller
from .display import completed
from .errors import LilaError
from .grounding import Grounded, Grounding
from .homing import Homing
from .inputs import InputDevice, InputFrame
from .instructions import Console, InstructionWorker, describe
from .observer import Observer
from .robot import Command, RobotBackend, RobotState
from .safety import SafetyConfig, SafetyFilter
from .scene import Scene
from .scoring import Scoring
from .session import MemoryLog, SessionLog
from .setting_up import SettingUp
from .speech import screen
from .stats import percentile_ms
from .view import Look, PersonView

log = logging.getLogger("lila.loop")

#: what a display's reset says on an arm that cannot teleport: recovering and homing a real arm are the
#: person's own act at the arm (the terminal's way is added where the session reads the terminal)
RESET_AT_THE_ARM = "reset not done: on a real arm, reset from your input device (its reset button)"
RESET_AT_THE_TERMINAL = ", or type reset at the terminal and press Enter"
RESET_ONLY_STOP = "; a display may only STOP"


class SessionContext:
    """The whole session (robot, scene, controller and its previews), for a device that declares itself
    ``privileged`` (the oracle operator, a labelled ceiling). Every other device's ``attach`` gets a
    ``PersonView``: what a person at the robot could see."""

    def __init__(self, loop: ControlLoop):
        self._loop = loop
        self.robot, self.scene, self.controller = loop.robot, loop.scene, loop.controller
        self.period = loop.period

    @property
    def task(self) -> str | None:
        return self._loop.task

    @property
    def grounded(self) -> Grounded | None:
        return self._loop.grounded

    @property
    def gripper_closed(self) -> bool:
        return self._loop.gripper_closed

    def submit_instruction(self, text: str) -> None:
        """A new instruction from the person; grounded in the background."""
        self._loop.submit_instruction(text)


@dataclass
class LoopOptions:
    control_hz: float = 20.0
    fast: bool = False
    steps: int | None = None
    duration_s: float | None = None
    seed: int | None = None
    task: str | None = None
    instruction: str | None = None
    stop_on_complete: bool = False
    #: score (and tell a simulated person) ``task`` whatever the instruction is grounded to: a study scores an
    #: episode against the person's intent, so a mis-grounded request is never another task's success
    fixed_task: bool = False
    console: bool = False  # read instructions from stdin during the session
    #: SIGTERM ends the session as Ctrl-C does (a session that is its process's own, lila-run's; never a pool's
    #: worker, which its pool stops with SIGTERM)
    on_sigterm: bool = False
    safety: SafetyConfig = field(default_factory=SafetyConfig)

    @property
    def someone_chooses(self) -> bool:
        """A person at the session chooses what comes after the task's completion (the displays and the terminal
        advise them): not when it ends on completion, nor in simulated time (a demonstration, a study's episode)."""
        return not (self.stop_on_complete or self.fast)


def _clean_axes(axes: tuple[Any, ...]) -> tuple[float, ...]:
    """Axes for the controller: non-finite values become 0 (the safety filter has latched on them), the rest
    clipped to [-1, 1]."""
    out = []
    for a in axes:
        try:
            v = float(a)
        except (TypeError, ValueError):
            v = math.nan
        out.append(min(1.0, max(-1.0, v)) if math.isfinite(v) else 0.0)
    return tuple(out)


def _valid_frame(frame: object) -> bool:
    return isinstance(frame, InputFrame) and isinstance(frame.axes, tuple) and isinstance(frame.events, frozenset)


class ControlLoop:
    def __init__(self, robot: RobotBackend, device: InputDevice, controller: Controller, options: LoopOptions,
                 scene: Scene | None = None, grounding: Grounding | None = None,
                 session_log: SessionLog | MemoryLog | None = None):
        self.robot, self.device, self.controller = robot, device, controller
        self.options, self.scene, self.grounding, self.log = options, scene, grounding, session_log
        self.period = 1.0 / options.control_hz
        self.clock: clock_mod.Clock = clock_mod.SimClock()
        self.grounded: Grounded | None = None
        self.task = options.task
        self.gripper_closed = False
        self.safety_counts: Counter[str] = Counter()
        self.scoring = Scoring()  # what this attempt at the task achieved
        self.controller_s: list[float] = []
        self.safety_s: list[float] = []
        self.periods: list[float] = []
        self.steps = 0
        self.final_speed: float | None = None  # joint speed after the final ramp-down: 0 when stopped
        self.warnings: list[str] = []
        self._warned: set[str] = set()
        self._last_frame: InputFrame | None = None
        self._last_fresh: float | None = None
        self._worker: InstructionWorker | None = None
        self.instruction = options.instruction
        self.controller_done = False  # a controller that finished its job (a scripted expert) ends the session
        self.arranged_for: str | None = None  # the task the scene is laid out for this episode
        self.set_up = SettingUp(self._warn)  # a task asked for, to be laid out once the arm is at rest
        self.last_record: dict[str, Any] | None = None  # the newest step record, for observers
        #: called with the session time after every step (pictures, displays); failures are theirs to handle.
        #: They run after the robot has been commanded, in the slack of the period; their time is reported
        #: (``observer_p99_ms``) and counts in the loop's own period measurement. An :class:`Observer` is
        #: also begun before the schedule starts.
        self.observers: list[Callable[[float], None]] = []
        self.observer_s: list[float] = []
        self.ramp_steps = 0  # logged steps of the final ramp to rest
        self.overruns = 0  # steps whose controller took longer than a period (a fault only in real time)
        #: the arm's joint limits (``q_min``, ``q_max``) once the session started (the summary's ``joint_range``)
        self.joint_range: dict[str, Any] | None = None
        self.homing = Homing(self._warn)  # a robot that cannot teleport, going home after a reset
        self.robot_faults = 0  # stops the robot made itself (RobotBackend.fault), each said once
        self._posted: set[str] = set()  # core events a display sent, applied at the next step
        self._confirmed = False  # a reset typed at the terminal, which counts as the person's own at the arm
        #: the hand is commanded only once the person (or the controller) asked for it: a session never opens a
        #: real hand at its start, which would drop what it holds
        self._hand_told = False
        self._posted_lock = threading.Lock()  # guards them, and the start of the grounding worker
        self._interrupted = False  # Ctrl-C pressed: the session ends at the next step
        self._reset_step = False  # this step did a reset (its time is the session's own work, see _tick)
        self.state: RobotState | None = None  # the robot's state this step acts on (what a person sees of it)
        self._stepped: RobotState | None = None  # a stepped session's next state (begin / advance)
        self._wall0 = 0.0  # when a stepped session began
        self.ended_by: str | None = None  # why the session ends, once its final ramp to rest begins
        self.teleports = True  # the robot's can_teleport, read once the session is prepared
        self.device_open = False  # the input device is attached and open (see open_device)
        self._view: PersonView | None = None  # the person-playing device's view, shown each step if it watches
        self._sheets: dict[str, object] = {}  # each task's sheet, read from the scene once
        self.started = False  # the device opened and the control schedule began (summary: ``started``)
        #: the seed of the session's layout and start posture: the one given, or one drawn for the session, so
        #: that a reset lays the same scene out again and the summary says how to lay it out once more
        self.seed = options.seed if options.seed is not None else secrets.randbits(31)

    # -- helpers -------------------------------------------------------------------------------------------
    def _warn(self, key: str, message: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.warnings.append(message)
            log.warning(message)

    def ground(self, utterance: str) -> Grounded | None:
        """Ground an instruction now (before the loop starts, so the loop never waits on it)."""
        if self.grounding is None:
            self.grounded = None
            return None
        result = self.grounding.understand(utterance)
        self.set_grounded(result)
        return result

    def submit_instruction(self, text: str) -> None:
        """Ground ``text`` off the loop; the result takes effect at the step it arrives. Thread-safe (the console,
        a simulated person and a display may each submit). A typed "stop" is STOP at once, as the key is. An
        instruction still waiting to be grounded is replaced by a newer one (logged): the newest is the one that
        counts."""
        if screen(text).kind == "stop":
            self.post_event("stop")
            log.warning("typed %r: STOP", text)
        self.instruction = text
        if self.grounding is None:
            log.info("instruction %r (no grounding configured)", text)
            return
        with self._posted_lock:
            if self._worker is None:
                self._worker = InstructionWorker(self.grounding)
            dropped = self._worker.submit(text)
        if dropped is not None and (self._worker.dropped <= 3 or self._worker.dropped % 100 == 0):
            log.warning("instruction %r dropped unread: a newer one replaced it before it was grounded "
                        "(%d dropped so far)", dropped, self._worker.dropped)

    def post_event(self, name: str) -> None:
        """A core event from outside the input device (a display's STOP button); thread-safe, applied at the
        next step together with the device's events. A display's ``enable`` is never the dead-man switch, and
        its ``reset`` does not recover or home an arm that cannot teleport (see :meth:`confirm_reset`)."""
        with self._posted_lock:
            self._posted.add(name)

    def confirm_reset(self) -> None:
        """A reset typed at the terminal (the console's ``reset`` line): the person's own, like the device's,
        so on a real arm it clears a robot fault, recovers and homes. Thread-safe."""
        with self._posted_lock:
            self._posted.add("reset")
            self._confirmed = True

    def _console_line(self, text: str) -> None:
        if text.strip().lower() == "reset":
            self.confirm_reset()
        else:
            self.submit_instruction(text)

    def _take_posted(self) -> tuple[frozenset[str], bool]:
        with self._posted_lock:
            posted, self._posted = frozenset(self._posted), set()
            confirmed, self._confirmed = self._confirmed, False
        return posted, confirmed

    def _hand(self) -> bool | None:
        """The gripper command this step: the loop's gripper state once the hand was asked for, else None."""
        return self.gripper_closed if self._hand_told else None

    def set_grounded(self, result: Grounded) -> None:
        if self.set_up.pending is not None and not (result.accepted and result.task == self.set_up.pending):
            self.set_up.cancel()  # the person said something newer: that set-up is not wanted any more
        self.grounded = result
        self.instruction = result.utterance
        if result.embedding is not None and not np.all(np.isfinite(result.embedding)):
            self._safety.note_nonfinite()
        if not (result.accepted and result.task) or (self.options.fixed_task and self.options.task):
            return
        if self.scene is None:
            self.task = result.task
        elif result.task not in self.scene.tasks:
            self._warn(f"task:{result.task}", f"instruction grounded to task {result.task!r}, which scene "
                                              f"{type(self.scene).__name__} does not have; nothing is scored")
        elif result.task != self.arranged_for:
            self.set_up.ask(result.task)  # set up at the first step the arm is at rest (see _set_up)
        else:
            self.set_up.cancel()  # the newest instruction wins: back to the task the scene is laid out for
            self.task = result.task

    def _set_up(self, state: RobotState, now: float) -> bool:
        """Lay the scene out for the task an instruction asked for, once the arm is at rest (``SettingUp``): the
        scene's own physics steps run with the arm's drives holding zero, so nothing moves the arm outside the
        filter. True once set up; the new task is scored from here."""
        task = self.set_up.ready(state, self._safety.previous, now)
        if task is None or self.scene is None:
            return False
        self.scene.arrange(task)
        self.arranged_for = self.task = task
        self.scoring.restart()
        log.info("the scene is set up for %s (the arm held at rest)", task)
        return True

    def _show(self) -> None:
        """Show a watching device's view what a person at the robot sees now (view.Look): the arm, the tool, the
        objects a person can see (``Scene.hidden`` left out), the gripper, the console; the task and its sheet."""
        if self._view is None or not self.device.watches:
            return
        state = self.state if self.state is not None else self.robot.state()  # the step's own: read once
        tool = state.ee_pose if state.ee_pose is not None and len(state.ee_pose) else self.robot.forward(state.q)
        scene, task = self.scene, self.task
        hidden = scene.hidden() if scene is not None else set()
        objects = {n: o for n, o in scene.visible().items() if n not in hidden} if scene is not None else {}
        if scene is not None and task is not None and task not in self._sheets:
            self._sheets[task] = scene.sheet(task)
        g = self.grounded
        understood = g.task if g is not None and g.accepted else None
        console = "" if g is None else (f"understood: {g.exemplar} ({g.task})" if g.accepted
                                         else f"not understood: {g.reason or 'please rephrase'}")
        mode = self.controller.mode
        look = Look(t=clock_mod.now(), q=tuple(float(x) for x in state.q),
                    tool=tuple(float(x) for x in np.asarray(tool, dtype=float)), gripper=float(state.gripper),
                    gripper_closed=bool(self.gripper_closed), objects=objects,
                    mode=None if mode is None else str(mode), understood=understood, console=console,
                    eye=scene.viewpoint if scene is not None else None)
        self._view.show(look, task, self._sheets.get(task) if task is not None else None)  # type: ignore[arg-type]

    def _deliver(self) -> None:
        """What the person typed or pressed in its view, taken as a display's is."""
        if self._view is None:
            return
        typed, pressed = self._view.taken()
        try:
            for text in typed:
                self.submit_instruction(text)
            for name in pressed:
                self.post_event(name)
        except Exception as exc:
            self._warn(f"view:{type(exc).__name__}", f"what the person typed or pressed was not taken: {exc}")

    def _read(self) -> tuple[InputFrame | None, bool]:
        try:
            self._show()
            frame = self.device.read()
        except Exception as exc:
            self._warn(f"read:{type(exc).__name__}", f"input device error: {exc}; no input until it recovers")
            return None, True
        finally:
            self._deliver()
        if frame is not None and not _valid_frame(frame):
            self._warn("badframe", f"input device returned {type(frame).__name__}, not an InputFrame; ignored")
            frame = None
        return frame, not self.device.connected

    # -- the step ------------------------------------------------------------------------------------------
    def _step(self, state: RobotState) -> RobotState:
        self.state = state
        now = self.clock.now()
        if self._worker is not None and (result := self._worker.poll(wait=self.options.fast)) is not None:
            self.set_grounded(result)
            log.info(describe(result))
        frame, disconnected = self._read()
        if frame is not None and frame.t is None:
            frame = replace(frame, t=now)
        posted, confirmed = self._take_posted()
        said_reset = notice = None
        device_events = frame.events if frame is not None else frozenset()
        if "reset" in posted and not (self.teleports or confirmed or "reset" in device_events):
            posted = posted - {"reset"}  # a display's reset on a real arm: the person's act at the arm is needed
            notice = RESET_AT_THE_ARM + (RESET_AT_THE_TERMINAL if self.options.console else "") + RESET_ONLY_STOP
            log.warning(notice)
        events = device_events | posted
        if "reset" in events:  # the robot's own recovery: on the person's reset only
            self.robot.recover()
        if "stop" in events:
            self.set_up.cancel()  # STOP is not the moment to lay out the scene
            self.homing.stop()  # nor to go on driving home
        if "reset" in events:
            state, said_reset = self._reset(state)
            self._reset_step = self.teleports  # laying the scene out again may take longer than a period
        # the device's freshness is noted after the reset: laying the scene out again takes time in a real-time
        # session that is the session's, not the device's silence
        self._safety.note_input(frame, disconnected)
        self._safety.note_events(posted)
        self._robot_fault()
        if frame is not None:
            self._last_frame, self._last_fresh = frame, now
        fresh = self._last_fresh is not None and now - self._last_fresh <= self.options.safety.input_timeout_s
        held = self._last_frame if fresh and self._last_frame is not None else InputFrame(axes=())
        ctl_frame = InputFrame(axes=_clean_axes(held.axes), events=events, t=now)

        if self.set_up.pending is not None and self._set_up(state, now):  # the scene's time, not the controller's
            state = self.robot.state()  # the scene's physics ran (the arm held): the state it left
        t0 = time.perf_counter()
        command: Command | None
        auto = "set-up" if self.set_up.pending is not None else "homing" if self.homing.active else None
        try:
            if self.set_up.pending is not None:
                command = Command.zero(self.robot.dof)
            elif self.homing.active:
                command = self.homing.command(state, self.clock.now())
            else:
                command = self.controller.act(state, ctl_frame, self.grounded)
            if not isinstance(command, Command):
                raise TypeError(f"act() returned {type(command).__name__}, not a Command")
        except Exception as exc:
            self._warn(f"ctl:{type(exc).__name__}", f"controller fault: {type(exc).__name__}: {exc}")
            command = None
        t1 = time.perf_counter()
        if command is not None and t1 - t0 > self.period:  # the controller's own compute time
            self.overruns += 1
            if self.options.fast:  # simulated time: counted and reported, so a study repeats bit for bit
                self._warn("overrun", f"controller took {(t1 - t0) * 1e3:.1f} ms, more than a period "
                                      f"({self.period * 1e3:.1f} ms); in simulated time this is counted "
                                      "(summary: overruns), the command is kept")
            else:  # real time: the arm cannot wait, the step is a fault
                self._warn("deadline", f"controller missed its deadline ({(t1 - t0) * 1e3:.1f} ms > "
                                       f"{self.period * 1e3:.1f} ms); commanding zero for that step")
                command = None
        if command is not None and command.info.get("done"):
            self.controller_done = True
        filtered = self._safety.filter(command, state)
        t2 = time.perf_counter()
        self.controller_s.append(t1 - t0)
        self.safety_s.append(t2 - t1)

        if "gripper" in events and not self._safety.latched:
            self.gripper_closed, self._hand_told = not self.gripper_closed, True
        if filtered.command.gripper is not None:
            self.gripper_closed, self._hand_told = filtered.command.gripper, True
        safe = replace(filtered.command, gripper=self._hand())
        self.robot.apply(safe)
        self.robot.step(self.period)
        new_state = self.robot.state()
        self.safety_counts.update(filtered.events)
        self._score(new_state)
        self._record(now, state, frame, events, command, safe, filtered.events, said_reset=said_reset, auto=auto,
                     notice=notice)
        self.steps += 1
        self._observe(now)
        return new_state

    def _observe(self, now: float) -> None:
        if self.observers:
            t0 = time.perf_counter()
            for observer in self.observers:
                observer(now)
            self.observer_s.append(time.perf_counter() - t0)

    def _robot_fault(self) -> None:
        """A robot that stopped a motion itself (``RobotBackend.fault``: a reflex, a limit, with its own error
        text) latches the filter's stop, said once per error; only a reset recovers it."""
        text = self.robot.fault()
        if text:
            if self._safety.latched != "robot_fault":  # a new fault (each one said, even with the same text)
                self.robot_faults += 1
            self._safety.note_robot_fault()
            self._warn(f"robot:{self.robot_faults}", f"the robot stopped the motion: {text}; press reset to "
                                                     "recover")

    def _reset(self, state: RobotState) -> tuple[RobotState, str]:
        """The ``reset`` event: the task starts over. A simulator puts the arm home at once and the scene's
        objects back where the session laid them out (scored afresh); a real arm goes home through the filter
        and its objects stay where they are. The instruction is kept, and said: never a shown instruction
        the arm ignores. Returns the state to act on and what was done, in a person's words."""
        home = self.robot.home
        objects = ""
        if self.teleports:
            state = self.robot.reset(self.seed)
            arm = "the arm is home"
            if self.scene is not None:
                self.scene.reset(self.seed)  # the session's own layout again
                # for the task asked for last (a set-up still waiting for the arm to rest included): the arm
                # was just put home, at rest
                task = self.set_up.pending or self.arranged_for
                self.set_up.cancel()
                if task is not None:
                    self.scene.arrange(task)
                    self.arranged_for = self.task = task
                state = self.robot.state()
                self.scoring.restart()
                objects = ", the objects are back where they started"
        elif home is not None:
            self.homing.start(home)  # a real arm goes home through the filter
            arm = "the arm goes home"
        else:  # an arm that is only ever moved through the filter, and has nowhere to go
            self._warn("nohome", f"reset: {type(self.robot).__name__} cannot teleport and has no home pose; "
                                 "the arm stays where it is")
            arm = "the arm stays where it is"
        if self.scene is not None and not objects:
            objects = ", the objects stay where they are"
        self.controller.reset(state)
        if self.teleports:  # a simulator's reset opened its hand
            self.gripper_closed, self._hand_told = False, False
        hand = "gripper open" if self.teleports else "the hand as it was"
        g = self.grounded
        if g is not None and g.accepted:
            told = f"still: {g.utterance!r} (a new instruction changes it)"
        elif self.grounding is not None:
            told = "no instruction: give one to start"
        else:
            told = hand
        said = f"reset: {arm}{objects}; {told}"
        log.info(said)
        return state, said

    def _record(self, now: float, state: RobotState, frame: InputFrame | None, events: frozenset[str],
                command: Command | None, safe: Command, safety_events: list[str], ramp: bool = False,
                said_reset: str | None = None, auto: str | None = None, notice: str | None = None) -> None:
        g = self.grounded
        self.last_record = {
            "t": now, "q": state.q, "axes": frame.axes if frame is not None else None,
            "events": events, "mode": self.controller.mode,
            "instruction": self.instruction,
            "exemplar": g.exemplar if g else None, "similarity": g.similarity if g else None,
            "accepted": g.accepted if g else None,
            "task": self.task, "cmd": None if command is None else command.joint_velocity,
            "cmd_safe": safe.joint_velocity, "gripper": self.gripper_closed,
            "gripper_width": float(state.gripper), "safety": safety_events,
            "ee": state.ee_pose[:3],
        }
        if ramp:
            self.last_record["ramp"] = True
        if said_reset is not None:  # what a reset did, for the log and the displays
            self.last_record["reset"] = said_reset
        if notice is not None:  # what the person is told this step that is not a reset (a refused one)
            self.last_record["notice"] = notice
        if auto is not None:  # the session moved or held the arm, not the person (a recording leaves it out)
            self.last_record["auto"] = auto
        if self.log is not None:
            self.log.append(self.last_record)

    @property
    def achieved(self) -> dict[str, bool]:
        """The subtasks this attempt at the task achieved (``Scoring``), for displays and callers."""
        return self.scoring.achieved

    def _score(self, state: RobotState) -> None:
        if self.scoring.score(self.scene, self.task, state) and self.task is not None:
            log.info(completed(self.task, advise=self.options.someone_chooses))  # once per attempt

    def _done(self) -> str | None:
        o = self.options
        if o.steps is not None and self.steps >= o.steps:
            return "steps"
        if o.duration_s is not None and self.clock.now() >= o.duration_s - 1e-9:
            return "duration"
        if o.stop_on_complete and self.scoring.complete:
            return "complete"
        if self.controller_done:
            return "done"
        if self._interrupted:
            return "interrupted"
        return None

    def _on_sigint(self, signum: int, frame: object) -> None:
        """The first Ctrl-C (or SIGTERM) ends the session at the next step, where nothing is half done (a
        KeyboardInterrupt raised mid-step could leave a lock held and the ramp-down waiting on it); a second one ends
        it at once, still with the ramp and the summary."""
        if self._interrupted:
            raise KeyboardInterrupt
        self._interrupted = True

    def _tick(self, started: float, k: int) -> float:
        """Advance time by one period; in real time sleep to the next tick and re-anchor when far behind."""
        if self.options.fast:
            self.clock.t = k * self.period  # type: ignore[attr-defined]  # no accumulated rounding
            return started
        excused, self._reset_step = self._reset_step, False
        target = started + k * self.period
        now = time.perf_counter()
        if now < target:
            time.sleep(target - now)
        elif now - target > self.period:
            # the first step does the session's one-time work (the first frame, first decode), a reset's step lays
            # the scene out again: neither is the loop falling behind
            if k > 1 and not excused:
                self._warn("behind", f"control loop is falling behind: a step took "
                                     f"{(now - target) * 1e3 + self.period * 1e3:.1f} ms at "
                                     f"{self.options.control_hz:g} Hz")
            return now - k * self.period
        return started

    def _ramp_down(self, state: RobotState, anchor: float) -> None:
        """Stop through the safety filter's ramp, one logged control period at a time (``"ramp": true``), so
        the log ends at rest; then hold zero. In real time each ramp step keeps the loop's schedule (from
        ``anchor``): a ramp of n steps takes n periods, the time the filter's braking rule assumes."""
        self._safety.latched = self._safety.latched or "stop"
        zero = Command.zero(self.robot.dof)
        for _ in range(int(math.ceil(max(self._safety.speed_cap) / self._safety.dv_max)) + 2):
            if not np.any(self._safety.previous):
                break
            now = self.clock.now()
            filtered = self._safety.filter(zero, state)
            safe = replace(filtered.command, gripper=self._hand())
            self.robot.apply(safe)
            self.robot.step(self.period)
            self._record(now, state, None, frozenset(), zero, safe, filtered.events, ramp=True)
            try:
                self._observe(now)
            except Exception:  # an observer that failed (it may be why we stop) must not cut the ramp short
                pass
            self.ramp_steps += 1
            self.safety_counts.update(filtered.events)
            state = self.robot.state()
            anchor = self._tick(anchor, self.steps + self.ramp_steps)
        self.robot.apply(replace(zero, gripper=self._hand()))
        self._safety.previous = np.zeros(self.robot.dof)
        self.final_speed = float(np.max(np.abs(self.robot.state().dq), initial=0.0))

    # -- the session ---------------------------------------------------------------------------------------
    def open_device(self) -> None:
        """Attach the input device (a person's view; the whole session only for a labelled oracle) and open it.
        ``run`` does it when nobody did before; a runner opens a device of its own first, to say that it is
        missing before asking the person anything (so a device keeps its time from its first ``read``, not
        from ``open``)."""
        if self.device_open:
            return
        if self.device.privileged:
            self.device.attach(SessionContext(self))
        else:
            self._view = PersonView(int(self.controller.input_axes or 2))
            self.device.attach(self._view)
        try:
            self._show()
            self.device.open()
            self._deliver()
        except BaseException:
            try:  # what it acquired before it failed (a backend initialised, a file opened) is released
                self.device.close()
            except Exception:
                pass
            raise
        self.device_open = True

    def close_device(self) -> None:
        """Close the input device if it is open (once); a failure is a warning, never lost session data."""
        if not self.device_open:
            return
        self.device_open = False
        try:
            self.device.close()
        except Exception as exc:
            self._warn("close", f"input device close failed: {exc}")

    def _prepare(self) -> RobotState:
        """Everything before the first step: the robot, the scene, the controller and the filter, the first
        instruction grounded (and its task set up), the console and the observers started."""
        # a simulator starts from its home pose; an arm that cannot teleport is taken as it is
        teleports = self.teleports = self.robot.can_teleport
        state = self.robot.reset(self.seed) if teleports else self.robot.state()
        if self.scene is not None:
            self.scene.reset(self.seed)
            if self.task is not None:
                self.scene.arrange(self.task)
                self.arranged_for = self.task
        self.controller.setup(self.robot)
        self.controller.reset(state)
        limits = self.robot.limits()
        self.joint_range = {"q_min": [float(x) for x in limits.q_min], "q_max": [float(x) for x in limits.q_max]}
        self._safety = SafetyFilter(self.options.safety, limits, self.period, self.clock.now, teleports=teleports)
        if self.options.instruction and self.grounding is not None and \
                (grounded := self.ground(self.options.instruction)) is not None:
            log.info(describe(grounded))
            if self.set_up.pending is not None and self._set_up(state, 0.0):  # at rest: set up before the clock
                state = self.robot.state()
        if self.options.console:
            Console(self._console_line).start()
        for observer in self.observers:  # before the schedule starts: e.g. the start picture, full size
            if isinstance(observer, Observer):
                observer.begin()
        return state

    # -- a session its caller steps (simulated time: a gymnasium environment, a program of one's own) ---------
    def begin(self) -> RobotState:
        """Start a session that the caller steps with :meth:`advance` and ends with :meth:`finish`, in
        simulated time (``options.fast``), every step through the same filter, records and scoring as ``run``.
        Returns the state the first step acts on."""
        if not self.options.fast:
            raise LilaError("a stepped session runs in simulated time (options.fast); a real-time one uses run()")
        if not self.robot.can_teleport:  # its arm moves in real time, whatever the caller does
            raise LilaError(f"a stepped session needs a simulator; {type(self.robot).__name__} is a real arm (use "
                            "run(), in real time)")
        self.clock = clock_mod.SimClock()
        with clock_mod.use(self.clock):
            state = self._prepare()
            self.open_device()
            self.clock.restart()
            self.started = True
        self._stepped, self._wall0 = state, time.perf_counter()
        return state

    def advance(self) -> RobotState:
        """One control step of a session begun with :meth:`begin`; returns the state the next step acts on.
        When to stop (a bound, completion) is the caller's to decide."""
        if self._stepped is None:
            raise LilaError("advance() before begin()")
        with clock_mod.use(self.clock):
            self._stepped = self._step(self._stepped)
            self._tick(0.0, self.steps)
        return self._stepped

    def finish(self, reason: str = "ended") -> dict[str, Any]:
        """End a stepped session: the ramp to rest, the device closed, the summary (written when logging)."""
        with clock_mod.use(self.clock):
            self.ended_by = reason
            try:
                if self._stepped is not None:
                    self._ramp_down(self._stepped, 0.0)
            finally:
                summary = self._end(time.perf_counter() - self._wall0, reason)
        return summary

    def run(self) -> dict[str, Any]:
        """Run until a bound, Ctrl-C or completion; always writes the summary. Returns it."""
        reason, error = "ended", None
        self.clock = clock_mod.SimClock() if self.options.fast else clock_mod.Clock()
        with clock_mod.use(self.clock):
            state = self._prepare()
            wall0 = anchor = time.perf_counter()
            # Ctrl-C, and with on_sigterm SIGTERM (`timeout`, a service manager), end the session at the next step with
            # its ramp and summary; only where Python handles signals (the main thread), never over an ignored one
            previous: dict[int, Any] = {}
            if threading.current_thread() is threading.main_thread():
                for sig in (signal.SIGINT, signal.SIGTERM) if self.options.on_sigterm else (signal.SIGINT,):
                    if signal.getsignal(sig) is not signal.SIG_IGN:
                        previous[sig] = signal.signal(sig, self._on_sigint)
            try:
                self.open_device()
                # loading models, laying out the scene and opening the device take no session time
                self.clock.restart()
                self.started = True
                wall0 = anchor = last = time.perf_counter()
                while (reason := self._done() or "") == "":
                    state = self._step(state)
                    anchor = self._tick(anchor, self.steps)
                    t = time.perf_counter()
                    self.periods.append(t - last)
                    last = t
                self.ended_by = reason
                self._ramp_down(state, anchor)
            except KeyboardInterrupt:
                reason = self.ended_by = "interrupted"
                self._ramp_down(state, anchor)
            except Exception as exc:
                reason = self.ended_by = "error"
                error = str(exc) if isinstance(exc, LilaError) else f"{type(exc).__name__}: {exc}"
                try:
                    self._ramp_down(state, anchor)  # an error stops the arm like any other end: a ramp
                except Exception:
                    try:  # the robot itself is failing: the last resort is to command zero
                        self.robot.apply(replace(Command.zero(self.robot.dof), gripper=self._hand()))
                    except Exception:
                        pass
            finally:
                for signum, handler in previous.items():
                    signal.signal(signum, handler if handler is not None else signal.SIG_DFL)
                summary = self._end(time.perf_counter() - wall0, reason, error)
        if error is not None:
            raise LilaError(error if self.steps == 0 else
                            f"session ended by an error after {self.steps} steps: {error}")
        return summary

    def _end(self, wall: float, reason: str, error: str | None = None) -> dict[str, Any]:
        """After the final ramp (or its failure): the device closed, the grounding thread stopped, the summary
        written when logging. Returns the summary."""
        self.close_device()
        if self._worker is not None:
            self._worker.close()
        summary = self.summary(wall, reason, error)
        if self.log is not None:
            self.log.write_summary(summary)
            self.log.close()
        return summary

    def summary(self, wall: float, reason: str, error: str | None = None) -> dict[str, Any]:
        sim_time = self.steps * self.period
        out = {
            "steps": self.steps,
            "duration_s": sim_time,
            "wall_s": wall,
            "loop_hz_mean": self.steps / wall if wall > 0 else 0.0,
            "loop_period_p99_ms": percentile_ms(self.periods, 99),
            "realtime_factor": sim_time / wall if wall > 0 else 0.0,
            "controller_p50_ms": percentile_ms(self.controller_s, 50),
            "controller_p99_ms": percentile_ms(self.controller_s, 99),
            "safety_p99_ms": percentile_ms(self.safety_s, 99),
            "observer_p99_ms": percentile_ms(self.observer_s, 99),
            "safety_events": dict(sorted(self.safety_counts.items())),
            "task": self.task,
            "instruction": self.instruction,
            "subtasks": dict(self.achieved) if self.scene is not None and self.task else None,
            "ended_by": reason,
            "started": self.started,
            "joint_range": self.joint_range,
            "seed": self.seed,
            "final_speed": self.final_speed,
            "ramp_steps": self.ramp_steps,
            "overruns": self.overruns,
            "warnings": self.warnings,
        }
        if error:
            out["error"] = error
        return out
