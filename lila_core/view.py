"""A person's view of a session: what someone at the robot could see, and nothing else.

A device that plays a person (the simulated user) is handed a :class:`PersonView`, never the robot, the scene or
the controller. It shows, at this instant and without delay (a person's own perception model adds the delay and
the noise):

- the arm's posture and the tool's pose, as a camera or the eye gives them;
- each object's visible pose (a marble is an object too);
- the gripper's opening, and whether the screen shows it closed;
- the console: the mode shown, and the answer to the last instruction (its task, as printed);
- the task the person wants done, and the scene's sheet for it (:class:`TaskSheet`): which object, which part to
  hold, where it goes, what done looks like, in visible terms — like the sheet a study's participants read.

What it never shows: the scripted expert's waypoints, physics internals (a grasp's constraint), the controller's
internals or its previews of an input's effect. A person learns what the inputs do by trying them.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np

from .clock import now
from .inputs import CORE_EVENTS

if TYPE_CHECKING:
    from .loop import ControlLoop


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
    named with that prefix) rests inside. 'reach': the tool to the ``target`` mark, within its opening's radius. ``height`` is the object's height above its frame's origin, ``bottom`` how far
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


class PersonView:
    """The one window a person-playing device has on a session (given to ``device.attach(view)``)."""

    def __init__(self, loop: "ControlLoop"):
        self._loop = loop

    @property
    def task(self) -> str | None:
        """The task the person wants done (their own intent)."""
        return self._loop.task

    def sheet(self) -> TaskSheet | None:
        """The current task's sheet, if the scene describes its tasks (``Scene.sheet``)."""
        scene, task = self._loop.scene, self._loop.task
        if scene is None or task is None:
            return None
        return scene.sheet(task)

    @property
    def axes(self) -> int:
        """How many axes the person's input has (they hold the device)."""
        return int(getattr(self._loop.controller, "input_axes", None) or 2)

    def look(self) -> Look:
        loop = self._loop
        state = loop.state if loop.state is not None else loop.robot.state()  # the step's own: read once
        tool = state.ee_pose if state.ee_pose is not None and len(state.ee_pose) else loop.robot.forward(state.q)
        objects = loop.scene.visible() if loop.scene is not None else {}
        g = loop.grounded
        understood = g.task if g is not None and g.accepted else None
        console = "" if g is None else (f"understood: {g.exemplar} ({g.task})" if g.accepted
                                         else f"not understood: {g.reason or 'please rephrase'}")
        mode = getattr(loop.controller, "mode", None)
        return Look(t=now(), q=tuple(float(x) for x in state.q),
                    tool=tuple(float(x) for x in np.asarray(tool, dtype=float)), gripper=float(state.gripper),
                    gripper_closed=bool(loop.gripper_closed), objects=objects,
                    mode=None if mode is None else str(mode), understood=understood, console=console)

    def submit_instruction(self, text: str) -> None:
        """Type an instruction, as at the console."""
        self._loop.submit_instruction(text)

    def press(self, name: str) -> None:
        """Press one of the session's own buttons (the page's STOP, Reset, Gripper, Mode, or any core event),
        taken with the next input the loop reads, as a display's are. Raises ValueError for a name that is not
        a core event."""
        if name not in CORE_EVENTS:
            raise ValueError(f"unknown event {name!r}; the buttons are {', '.join(sorted(CORE_EVENTS))}")
        self._loop.post_event(name)
