"""What practice before a session is given and gives back: the contract between the one who builds the worlds
(the session's runner, a study) and a device that practises in them (``InputDevice.practise``; the simulated
person owns how it practises)."""
from __future__ import annotations

from dataclasses import dataclass, field

from .controller import Controller
from .robot import RobotBackend
from .scene import Scene


@dataclass
class World:
    """One world of the practising device's own: built once, reset with a new layout for every attempt."""

    robot: RobotBackend
    scene: Scene
    controller: Controller


@dataclass
class Practice:
    """What a practice used: simulated seconds in all and on each task, and the order the tasks came first."""

    used_s: float = 0.0
    by_task: dict[str, float] = field(default_factory=dict)
    order: list[str] = field(default_factory=list)

    def place(self, task: str) -> int | None:
        """The task's place in the practice order (0: practised first; None: never practised)."""
        return self.order.index(task) if task in self.order else None
