"""The input-device contract: what every joystick, switch or replay file turns into."""
from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .grounding import Grounding
    from .practice import Practice, World
    from .safety import SafetyConfig

#: Events the core acts on; devices may emit others, which are logged.
CORE_EVENTS = frozenset({"gripper", "mode", "reset", "stop", "enable"})


@dataclass(frozen=True)
class InputFrame:
    """One reading of a device. Axes are in [-1, 1]; ``t`` is filled by the loop when left out."""

    axes: tuple[float, ...]
    events: frozenset[str] = field(default_factory=frozenset)
    t: float | None = None


class InputDevice(ABC):
    """A source of frames. ``read`` must never block the loop for more than a millisecond.

    A device that holds a state (a joystick held still) returns it on every read; ``None`` means no data, and
    ``None`` for longer than ``safety.input_timeout_s`` stops the robot (``stale_input``).
    """

    #: False while the device is unplugged or its stream has ended; the loop logs ``input_disconnected``
    connected: bool = True
    #: what the person does to connect it again, as the displays say while it is not (the page's pad: open the page)
    reconnect: str = "plug it back in"
    #: True: ``open`` reads the running session (a simulated person's view, the page's pad), so the device is
    #: opened only when the session starts. False (a device of its own): the runner opens and closes it once
    #: first, so that a missing device is said before anything is asked or written
    needs_session: bool = False
    #: True: the device looks at the session (a simulated person): before each ``read`` its ``PersonView`` is
    #: shown what a person at the robot sees now (``look()``, ``task``, ``sheet()``)
    watches: bool = False
    #: True: the device reads the terminal itself (the keyboard), so the session's instruction console stays off
    reads_terminal: bool = False
    #: True: the device types its own instruction (a simulated person's request), so nobody is asked for one
    types_instructions: bool = False
    #: the display (a ``register_displays`` name) the device brings when no window shows the arm (the keyboard:
    #: ``web``, the operator's page), unless the setup turns the page off; None: none
    default_display: str | None = None
    #: the display the device's frames come from (the web page's pad: ``web``): a setup with this input gets that
    #: display, and no other; None: a device of its own
    needs_display: str | None = None
    #: True only for a labelled ceiling (the oracle): ``attach`` is handed the whole session (``SessionContext``:
    #: robot, scene, controller), not a person's view. Never set it for a person or a person's device
    privileged: bool = False
    #: True: the device plays a study's operator (a simulated person, or a labelled ceiling): its config takes a
    #: ``seed`` (and the study's ``--user`` fields); ``lila study`` builds its users from the one installed
    plays_person: bool = False
    #: simulated seconds the device practises the method before a session (a simulated person); 0: it does not,
    #: and ``practise`` is never called
    practice_s: float = 0.0

    def attach(self, view: Any) -> None:
        """Before ``open``: the session's ``PersonView`` (what a person at the robot sees), or the whole
        ``SessionContext`` for a ``privileged`` device. The default keeps nothing."""

    def from_display(self, source: Any) -> None:
        """Before ``open``, for a device that ``needs_display``: what that display hands it
        (``Display.for_device``; the web page's pad is handed the page it reads); for a device that
        ``reads_terminal``, the status-line display's :class:`lila_core.display.TerminalPrompt` (to show what is
        being typed). A device that both needs a display and reads the terminal is handed each: it tells them apart
        by type. The default keeps nothing."""

    def open(self) -> None:
        """Acquire the device. Raise :class:`lila_core.LilaError` with a clear message when it is missing."""

    @abstractmethod
    def read(self) -> InputFrame | None:
        """Return the newest frame, or None when there is no data."""

    def close(self) -> None:
        """Release the device; called once, also after errors."""

    def controls(self) -> list[str]:
        """What each key or button does, for the banner a person sees at the start of a session."""
        return []

    def practise(self, make_world: Callable[[], World], grounding: Grounding | None, seed: int,
                 safety: SafetyConfig | None = None, tasks: Sequence[str] | None = None) -> Practice:
        """Practise the method for ``practice_s`` of simulated time before the session, in worlds of the device's
        own (``make_world`` builds one; the session's world is never handed over), on ``tasks`` (None: every task
        of the scene) under ``safety``; say where the time went. Called only when ``practice_s`` > 0 and the robot
        can be reset (never beside a real arm)."""
        from .practice import Practice

        return Practice()

    def experience(self) -> dict[str, Any] | None:
        """What practice taught, for a study that practises once per person and method and hands it to each
        episode's fresh device of the same person (``recall``); None: nothing to hand on."""
        return None

    def recall(self, experience: dict[str, Any]) -> None:
        """Take back what ``experience`` gave, before an episode."""
