"""A person's view of a session: what someone at the robot could see, and nothing else.

A device that plays a person (the simulated user) is handed a :class:`PersonView`, never the robot, the scene or
the controller: the session shows it what a person sees at every step. It shows, at this instant and without
delay (a person's own perception model adds the delay and
the noise):

- the arm's posture and the tool's pose, as a camera or the eye gives them;
- each object's pose, where it can be seen (a marble is an object too; what is inside an opaque container or
  behind the arm is not: ``Scene.hidden``), and where the person looks from (``Scene.viewpoint``);
- the gripper's opening, and whether the screen shows it closed;
- the console: the mode shown, and the answer to the last instruction (its task, as printed);
- the task the person wants done, and the scene's sheet for it (:class:`TaskSheet`): which object, which part to
  hold, where it goes, what done looks like, in visible terms — like the sheet a study's participants read.

What it never shows: the scripted expert's waypoints, physics internals (a grasp's constraint), the controller's
internals or its previews of an input's effect. A person learns what the inputs do by trying them.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from .errors import LilaError
from .inputs import CORE_EVENTS


@dataclass(frozen=True)
class Seen:
    """An object as seen: where it is and how it is turned (position, quaternion xyzw, world frame)."""

    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Part:
    """A part of an object, in the object's own frame: its centre, and the horizontal direction across it that
    a two-finger gripper closes along (the handle's width)."""

    name: str
    offset: tuple[float, float, float]
    across: tuple[float, float, float] = (0.0, 1.0, 0.0)


@dataclass(frozen=True)
class Opening:
    """Where something goes, in the target object's own frame: the centre of its floor (or surface) and of its
    rim, and how far from the centre a thing is still inside (radius, or the half-widths of a box)."""

    floor: tuple[float, float, float]
    rim: tuple[float, float, float]
    inside: tuple[float, ...]  # (radius,) or (half-x, half-y)


@dataclass(frozen=True)
class TaskSheet:
    """A task in visible terms. ``kind`` 'place': the ``object`` held by ``hold`` goes into (or onto) ``target``'s
    ``opening``, and is done when it rests there, let go. 'pour': the ``object`` (a container, whose lip it pours
    from is ``mouth`` in its frame) is tipped over ``target``'s opening until what it holds (``contents``, objects
    named with that prefix) rests inside. 'reach': the tool to the ``target`` mark, within its opening's radius.
    ``height`` is the object's height above its frame's origin, ``bottom`` how far
    its lowest point lies below it; ``words`` is the sheet as a participant reads it."""

    task: str
    kind: Literal["place", "pour", "reach"]
    object: str
    target: str
    opening: Opening
    words: str
    hold: Part | None = None
    height: float = 0.0
    bottom: float = 0.0
    mouth: tuple[float, float, float] | None = None
    contents: str | None = None


@dataclass(frozen=True)
class Look:
    """One instant as a person sees it (no delay, no noise: the person's own perception adds those)."""

    t: float
    q: tuple[float, ...]  # the arm's posture
    tool: tuple[float, ...]  # the tool's pose: position (3) + quaternion xyzw (4)
    gripper: float  # the fingers' opening (m)
    gripper_closed: bool  # as the screen shows it
    objects: dict[str, Seen] = field(default_factory=dict)
    mode: str | None = None  # as the console shows it
    understood: str | None = None  # the task the console says the last instruction was understood as
    console: str = ""  # the console's last answer, in words
    eye: tuple[float, float, float] | None = None  # where the person looks from (Scene.viewpoint), if said


class PersonView:
    """The one window a person-playing device has on a session (given to ``device.attach(view)``).

    It holds what the session shows it and nothing else: no robot, scene, controller or loop is reachable from it.
    A device that ``watches`` is shown a new :class:`Look` (and the task and its sheet) before each of its reads;
    what it types or presses waits here until the session takes it, right after that read.
    """

    def __init__(self, axes: int = 2):
        self._axes = int(axes)
        self._look: Look | None = None
        self._task: str | None = None
        self._sheet: TaskSheet | None = None
        self._typed: list[str] = []
        self._pressed: list[str] = []

    @property
    def task(self) -> str | None:
        """The task the person wants done (their own intent)."""
        return self._task

    def sheet(self) -> TaskSheet | None:
        """The current task's sheet, if the scene describes its tasks (``Scene.sheet``)."""
        return self._sheet

    @property
    def axes(self) -> int:
        """How many axes the person's input has (they hold the device)."""
        return self._axes

    def look(self) -> Look:
        """What a person at the robot sees now (for a device that ``watches``)."""
        if self._look is None:
            raise LilaError("the session shows a person's view only to a device that watches (InputDevice.watches)")
        return self._look

    def submit_instruction(self, text: str) -> None:
        """Type an instruction, as at the console (the session grounds it right after this read)."""
        self._typed.append(text)

    def press(self, name: str) -> None:
        """Press one of the session's own buttons (the page's STOP, Reset, Gripper, Mode, or any core event),
        taken with the next input the loop reads, as a display's are. Raises ValueError for a name that is not
        a core event."""
        if name not in CORE_EVENTS:
            raise ValueError(f"unknown event {name!r}; the buttons are {', '.join(sorted(CORE_EVENTS))}")
        self._pressed.append(name)

    # -- the session's side ------------------------------------------------------------------------------------
    def show(self, look: Look, task: str | None, sheet: TaskSheet | None) -> None:
        """What the person sees now (the session, before the device's read)."""
        self._look, self._task, self._sheet = look, task, sheet

    def taken(self) -> tuple[list[str], list[str]]:
        """What was typed and pressed since the last time (the session, after the device's read)."""
        # popped one by one: a device that types from a thread of its own (the terminal) never loses a line
        typed = [self._typed.pop(0) for _ in range(len(self._typed))]
        pressed = [self._pressed.pop(0) for _ in range(len(self._pressed))]
        return typed, pressed
