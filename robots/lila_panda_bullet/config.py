"""Configs of the Panda robot and the breakfast scene (importable without PyBullet)."""
from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from lila_core import RobotConfig


class PandaConfig(RobotConfig):
    physics_hz: float = Field(240.0, ge=60, le=2000, description="PyBullet steps per second")
    reset_noise: float = Field(0.0, ge=0, le=0.3, description="std (rad) of noise on the home pose at reset")
    dispatch_jitter_s: float = Field(0.0, ge=0, le=0.2, description="random delay of commands and state reads")
    seed: int = Field(0, description="seed of the jitter")
    @model_validator(mode="after")
    def _rates_divide(self) -> PandaConfig:
        """Physics steps a whole number of times per control period, or simulated time would drift."""
        ratio = self.physics_hz / self.control_hz
        if abs(ratio - round(ratio)) > 1e-6:
            fits = [f"{self.physics_hz / k:g}" for k in range(1, int(self.physics_hz) + 1)
                    if self.physics_hz % k == 0 and 10 <= self.physics_hz / k <= 240][::-1]
            raise ValueError(f"control_hz {self.control_hz:g} does not divide physics_hz {self.physics_hz:g}; "
                             f"use one of {', '.join(fits)} Hz, or set robot.physics_hz")
        return self

    camera_width: int = Field(640, ge=32, le=1920, description="pictures: frame width (px)")
    camera_height: int = Field(480, ge=32, le=1080, description="pictures: frame height (px)")
    camera_top: bool = Field(True, description="pictures: a square view from above beside the angled one")
    camera_plumb: bool = Field(True, description="pictures: a line drawn straight down from the hand (where it is, "
                                                 "how high), and the view from above saying the hand's height")


class BreakfastConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    randomize: float = Field(0.02, ge=0, le=0.08, description="std (m) of object placement noise per seed")
    marbles: int = Field(10, ge=8, le=30, description="marbles in the blue cup")
    expert_wander: float = Field(
        0.0, ge=0, le=0.1, description="m/s: the scripted expert's hand drifts off its path (standard deviation per "
                                       "axis; the drift keeps its direction for about 1 s and fades within 10 cm of "
                                       "a waypoint) and goes on from wherever it is, so its demonstrations pass "
                                       "beside the path too (0: none)")
    pour_pivot: Literal["hand", "lip"] = Field(
        "hand", description="the pour's waypoints tip the cup about the hand, or about its lip held over the "
                            "target (as a person pours; docs/breakfast.md has what each measured)")
