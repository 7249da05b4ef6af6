"""The FR3 as a robot backend: state from the arm, commands as joint velocities through the core's safety filter
at the session's rate, handed to the 1 kHz link process (link.py); the hand through its own process."""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from lila_core import (Command, ConfigError, LilaError, RobotBackend, RobotDescription, RobotLimits,
                       RobotState)
from scipy.spatial.transform import Rotation

from . import arm
from .config import FrankaConfig


class FrankaRobot(RobotBackend):
    """Hardware: it never teleports (``reset`` drives it home through the filter) and starts where it is."""

    dof = 7
    can_teleport = False
    home = arm.HOME

    def __init__(self, config: FrankaConfig):
        from .link import ArmLink

        if not config.host:
            raise ConfigError("robot.host: the FR3's address is required, e.g. --set robot.host=172.16.0.2 "
                              "(or 127.0.0.1 for franka-sim; docs/franka.md)")
        try:
            import pylibfranka  # noqa: F401
        except ImportError:
            raise ConfigError("robot franka needs pylibfranka: pip install 'lila[franka]'") from None
        self.config, self.control_hz = config, config.control_hz
        try:
            self.link = ArmLink(config.host, config.realtime == "enforce", config.connect_timeout_s)
        except (TimeoutError, ConnectionError) as exc:
            raise ConfigError(f"robot.host: {exc}") from None
        self.f_t_ee = np.eye(4)  # the tool frame past the flange (the arm's own F_T_EE; franka-sim has none)
        self.hand = None
        if config.gripper:
            from .gripper import Hand

            self.hand = Hand(config.host, config.grasp_force)
        self.t0 = time.monotonic()
        self.urdf: Path | None = None

    def limits(self) -> RobotLimits:
        return RobotLimits(q_min=arm.Q_MIN, q_max=arm.Q_MAX, dq_max=arm.DQ_MAX,
                           jacobian=lambda st: self.jacobian(st.q))

    def reset(self, seed: int | None = None) -> RobotState:
        return self.state()  # never a teleport: the loop drives a real arm home through the filter

    def apply(self, command: Command) -> None:
        v = command.joint_velocity if command.joint_velocity is not None else np.zeros(7)
        self.link.command(np.asarray(v, dtype=float))
        if self.hand is not None and command.gripper is not None:
            self.hand.set(bool(command.gripper))

    def step(self, dt: float) -> None:
        """The arm moves on its own 1 kHz clock; the loop's schedule paces the session. A lost robot ends it."""
        if not self.link.process.is_alive():
            raise LilaError(f"the connection to the FR3 is lost: {self.link.error()}")

    def fault(self) -> str | None:
        """The robot's own error text while a motion is aborted, else None (a lost robot ends the session in
        ``step`` instead)."""
        return (self.link.error() or None) if self.link.process.is_alive() else None

    def recover(self) -> None:
        """libfranka's automatic error recovery: only on the person's reset, never by itself."""
        if self.link.error():
            self.link.recover()

    def state(self) -> RobotState:
        q, dq, _, _ = self.link.read()
        width = float(self.hand.width.value) if self.hand is not None else 0.0
        return RobotState(q=q, dq=dq, ee_pose=self.forward(q), gripper=width, t=time.monotonic() - self.t0)

    def forward(self, q: np.ndarray) -> np.ndarray:
        T = arm.tool_pose(q, self.f_t_ee)
        return np.concatenate([T[:3, 3], Rotation.from_matrix(T[:3, :3]).as_quat()])  # x, y, z, w

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        return arm.jacobian(q, self.f_t_ee)

    def description(self) -> RobotDescription:
        """A kinematic URDF generated from the DH table (arm.urdf), for the end-effector baseline's solver."""
        if self.urdf is None:
            self.urdf = Path(tempfile.mkdtemp(prefix="lila-fr3-")) / "fr3.urdf"
            self.urdf.write_text(arm.urdf(self.f_t_ee))
        return RobotDescription(str(self.urdf), arm.JOINTS, arm.TOOL, ())

    def close(self) -> None:
        self.link.close()
        if self.hand is not None:
            self.hand.close()
        if self.urdf is not None:
            self.urdf.unlink(missing_ok=True)
            self.urdf.parent.rmdir()
