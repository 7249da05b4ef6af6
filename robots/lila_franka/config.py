"""The FR3's settings (importable without pylibfranka)."""
from __future__ import annotations

from typing import Literal

from pydantic import Field

from lila_core import RobotConfig


class FrankaConfig(RobotConfig):
    host: str | None = Field(None, description="the robot's (or franka-sim's) address, e.g. 172.16.0.2; required")
    realtime: Literal["ignore", "enforce"] = Field(
        "ignore", description="libfranka's real-time check: 'enforce' on a real-time kernel (a real arm), "
                              "'ignore' elsewhere (the protocol simulator)")
    gripper: bool = Field(True, description="drive the Franka Hand (its server on the robot's port 1338)")
    grasp_force: float = Field(20.0, gt=0, le=70, description="N the fingers press with when they close")
    connect_timeout_s: float = Field(10.0, gt=0, le=60, description="how long to wait for the robot to answer")
