"""Robot backends, their state and limits, and the command they execute."""
from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .errors import LilaError


@dataclass
class RobotState:
    """What a backend reports after each step. ``ee_pose`` is position (3) + quaternion xyzw (4)."""

    q: np.ndarray
    dq: np.ndarray
    ee_pose: np.ndarray
    gripper: float  # opening width in metres (0 when closed)
    t: float


@dataclass
class RobotLimits:
    """Limits the safety filter enforces; ``jacobian(state)`` (6×n, linear rows first) enables the ee-speed rule."""

    q_min: np.ndarray
    q_max: np.ndarray
    dq_max: np.ndarray  # datasheet joint speed limits, rad/s (or m/s for prismatic joints)
    jacobian: Callable[[RobotState], np.ndarray] | None = None
    #: the acceleration (rad/s^2) the arm follows the filter's commands with, when it is lower than the filter's
    #: own limit (a real arm's driver that limits its own stream): the filter ramps and brakes within it
    ddq_max: float | None = None


@dataclass
class Command:
    """What a controller asks for: joint velocities, or an end-effector twist (vx, vy, vz, wx, wy, wz).

    ``gripper`` is True to close, False to open, None to keep the loop's gripper state (toggled by the
    ``gripper`` event).
    """

    joint_velocity: np.ndarray | None = None
    ee_twist: np.ndarray | None = None
    gripper: bool | None = None
    info: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def zero(cls, dof: int) -> Command:
        return cls(joint_velocity=np.zeros(dof))


class RobotConfig(BaseModel):
    """Fields every robot section has; a robot plugin's config model subclasses this."""

    model_config = ConfigDict(extra="forbid")
    control_hz: float = Field(20.0, gt=0, le=1000, description="control loop rate")
    headless: bool = Field(False, description="no GUI window, even when a display exists")


@dataclass(frozen=True)
class RobotDescription:
    """The arm's kinematic model, for controllers that solve their own inverse kinematics (the placo QP of
    ``endeff``): a URDF, the names of the joints the backend drives (in ``q`` order), the tool frame, and the
    URDF's other movable joints (fingers), which such a solver holds fixed."""

    urdf: str
    joints: tuple[str, ...]
    tool_frame: str
    other_joints: tuple[str, ...] = ()


@lru_cache(maxsize=8)
def kinematic_urdf(path: str) -> str:
    """The URDF at ``path`` as text, without its visual and collision geometry: all that forward kinematics
    and Jacobians read (frames, joints, inertias), and a kinematics library parses it in milliseconds where
    loading the meshes takes half a second, once per episode of a study."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise LilaError(f"cannot read the robot's URDF {path}: {exc}") from None
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    return ET.tostring(root, encoding="unicode")


@dataclass
class Physics:
    """The simulator a simulated robot runs in, for scenes that build objects in it.

    ``engine`` names it (``"pybullet"``); ``client`` is the engine's own API object (a PyBullet
    ``BulletClient``); ``robot_id`` the arm's body in it; ``fingers`` the gripper's finger links and ``hand`` the
    link a held object is fixed to; the robot calls
    every ``after_step(gripper_closed)`` callback after each control step and after a reset (scenes attach
    what the fingers hold there).
    """

    engine: str
    client: Any
    robot_id: int
    fingers: tuple[int, ...] = ()
    hand: int = -1
    after_step: list[Callable[[bool], None]] = field(default_factory=list)


def require_physics(robot: RobotBackend, engine: str, who: str) -> Physics:
    """The robot's ``physics()`` if it runs in ``engine``; a LilaError that says so otherwise."""
    physics = robot.physics()
    if physics is None or physics.engine != engine:
        has = "no simulator" if physics is None else f"a {physics.engine} simulation"
        raise LilaError(f"{who} needs a robot simulated in {engine}; {type(robot).__name__} has {has}")
    return physics


class Renderer(ABC):
    """A camera that draws away from the control thread, for displays that want several frames a second:
    ``request`` hands a snapshot of the world over (cheap, on the loop's thread); the frame arrives later."""

    @abstractmethod
    def request(self, scale: float) -> bool:
        """Start drawing the world as it is now at ``scale`` × the camera size; False (nothing started) while
        the previous frame is still being drawn."""

    @abstractmethod
    def take(self) -> np.ndarray | None:
        """The newest frame (H×W×3 uint8) finished since the last call, or None."""

    def close(self) -> None:
        """Stop drawing; called once when the session ends."""


class RobotBackend(ABC):
    """A simulated or real arm driven by joint velocities at the loop's rate."""

    dof: int
    #: the control rate the backend was configured for (its ``robot.control_hz``)
    control_hz: float = 20.0
    #: whether ``reset`` may put the arm anywhere at once (a simulator). A backend that cannot (a real arm) sets
    #: this False and gives ``home``: a ``reset`` event then drives it home through the safety filter instead
    can_teleport: bool = True
    home: np.ndarray | None = None
    #: True while the backend shows a window of its own (a simulator's GUI): no camera view is drawn for it
    gui: bool = False
    #: a camera view, ``render(scale=...)`` -> H×W×3 uint8 (pictures, displays), or None for a robot with no
    #: camera; a backend that has one defines the method
    render: Callable[..., np.ndarray] | None = None

    @abstractmethod
    def limits(self) -> RobotLimits:
        """Joint limits and, optionally, the Jacobian."""

    @abstractmethod
    def reset(self, seed: int | None = None) -> RobotState:
        """Return to the home pose."""

    @abstractmethod
    def apply(self, command: Command) -> None:
        """Hold these safety-filtered joint velocities until the next apply; ``command.gripper``: True close,
        False open, None leave the hand as it is (a session sends None until the person first uses the gripper)."""

    @abstractmethod
    def step(self, dt: float) -> None:
        """Advance by one control period; a simulator steps its physics, a real robot waits for its driver."""

    @abstractmethod
    def state(self) -> RobotState:
        """The current state."""

    def forward(self, q: np.ndarray) -> np.ndarray | None:
        """End-effector pose (position + quaternion xyzw) at joint positions ``q``, or None without kinematics.

        Simulated users and pictures use it to predict where an input would take the arm."""
        return None

    def jacobian(self, q: np.ndarray) -> np.ndarray | None:
        """The 6×dof tool Jacobian (linear rows first, world frame) at ``q``, or None without kinematics."""
        return None

    def description(self) -> RobotDescription | None:
        """The kinematic model for controllers that solve their own IK, or None."""
        return None

    def physics(self) -> Physics | None:
        """The simulator handle for scenes that build in it (see :class:`Physics`), or None (a real arm)."""
        return None

    def renderer(self) -> Renderer | None:
        """A :class:`Renderer` that draws off the control thread, or None: displays then fall back to a
        ``render(scale=...)`` method in the period's slack, when the backend has one."""
        return None

    def fault(self) -> str | None:
        """The robot's own error text while it has stopped a motion itself (a reflex, a limit it enforces), or
        None. The loop latches the safety filter's stop on it (``robot_fault``) and logs the text once."""
        return None

    def recover(self) -> None:
        """Clear such a stop (a real arm's error recovery); the loop calls it on a ``reset`` event only."""

    def close(self) -> None:
        """Release the simulator or the connection."""
