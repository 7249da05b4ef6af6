"""The FR3 as a robot backend: state from the arm, commands as joint velocities through the core's safety filter
at the session's rate, handed to the 1 kHz link process (link.py); the hand through its own process."""
from __future__ import annotations

import logging
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from lila_core import Command, ConfigError, LilaError, RobotBackend, RobotDescription, RobotLimits, RobotState

from . import arm
from .config import FrankaConfig
from .link import ACCEL

log = logging.getLogger("lila.franka")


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
            self.link = ArmLink(config.host, config.realtime == "enforce", config.connect_timeout_s,
                                config.control_hz)
        except (TimeoutError, ConnectionError) as exc:
            raise ConfigError(f"robot.host: {exc}") from None
        if not self.link.realtime():
            log.warning("the FR3's 1 kHz link runs without real-time priority (not permitted for this user): a "
                        "busy machine can miss the robot's cycles and stop its motion (docs/franka.md)")
        self.f_t_ee = self.link.tool_frame()  # the arm's own F_T_EE (identity on franka-sim, which has no hand)
        self.recovery_asked = 0  # the fault a reset asked the robot to recover from
        self.hand = None
        self.hand_said = False
        self.t0 = time.monotonic()
        self.urdf: Path | None = None
        if config.gripper:
            from .gripper import Hand

            try:
                self.hand = Hand(config.host, config.grasp_force)
            except BaseException:
                self.link.close()
                raise

    def limits(self) -> RobotLimits:
        # the filter ramps and brakes within what the 1 kHz link follows (its acceleration, less a share for the
        # jerk phase's lag), so its braking before the joint limits holds on the arm
        return RobotLimits(q_min=arm.Q_MIN, q_max=arm.Q_MAX, dq_max=arm.DQ_MAX,
                           jacobian=lambda st: self.jacobian(st.q), ddq_max=0.85 * ACCEL)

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
        if self.hand is not None and self.hand.error.value and not self.hand_said:
            self.hand_said = True  # the arm goes on; the gripper key does nothing, and the person is told why
            log.warning("the Franka Hand does not answer: %s (robot.gripper=false for an arm without one)",
                        self.hand.error.value.decode("utf-8", "replace"))

    def fault(self) -> str | None:
        """The robot's own error text while a motion is aborted and no recovery of it was asked for, else None
        (a lost robot ends the session in ``step`` instead)."""
        if not self.link.process.is_alive() or self.link.faults() <= self.recovery_asked:
            return None
        return self.link.error() or None

    def recover(self) -> None:
        """libfranka's automatic error recovery of the fault latched now: only on the person's reset."""
        if self.link.error():
            self.recovery_asked = self.link.faults()
            self.link.recover()

    def state(self) -> RobotState:
        q, dq, _ = self.link.read()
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
