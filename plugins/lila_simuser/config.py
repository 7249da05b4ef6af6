"""The simulated user's configuration: one model of a person for every method, and the presets it comes in."""
from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

#: the people the presets model (fields a setup gives override them). ``oracle`` is no person: the privileged
#: planner kept as a ceiling, with the practised person's timing and hand
PRESETS: dict[str, dict[str, object]] = {
    "practised": {"interval_s": (0.2, 0.35), "delay_s": 0.15, "noise": 0.08, "noise_floor": 0.02,
                  "choice_s": 0.4, "dead_zone_m": 0.004},
    "novice": {"interval_s": (0.35, 0.6), "delay_s": 0.25, "noise": 0.18, "noise_floor": 0.05,
               "choice_s": 0.8, "dead_zone_m": 0.008, "practice_s": 60.0},
    "oracle": {"interval_s": (0.2, 0.35), "delay_s": 0.15, "noise": 0.08, "noise_floor": 0.02,
               "choice_s": 0.4, "dead_zone_m": 0.004, "practice_s": 0.0, "horizon_s": 0.6},
}


class SimUserConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    preset: Literal["practised", "novice", "oracle"] = Field(
        "practised", description="the person modelled (oracle: the privileged planner, a ceiling, never a "
                                 "person); fields given here override it")
    seed: int = Field(0, description="the user's own randomness (timing, noise, practice)")
    request: str | None = Field(None, description="an instruction the user types at the start of the session, "
                                                   "when none has been given")
    practice_s: float = Field(180.0, ge=0, le=3600, description="simulated seconds of practice with the method "
                              "on the same scene before the session (the paper's participants had 3 minutes)")
    interval_s: tuple[float, float] = Field((0.2, 0.35), description="range of the time between corrections")
    delay_s: float = Field(0.15, ge=0, le=2, description="perception delay: decisions use the arm as it was")
    see_noise_m: float = Field(0.002, ge=0, le=0.05, description="perceptual noise (std) of a seen position")
    see_noise_rad: float = Field(0.02, ge=0, le=0.5, description="perceptual noise (std) of a seen angle")
    see_depth_factor: float = Field(3.0, ge=1, le=20, description="how many times worse a position is judged "
                                    "along the line of sight from where the person looks (Scene.viewpoint) "
                                    "than across it")
    see_drift_s: float = Field(1.0, ge=0, le=30, description="time constant (s) over which a misjudged position or "
                               "angle drifts to a new error (0: each look afresh): what is still looks still")
    noise: float = Field(0.08, ge=0, le=1, description="hand noise std per unit of command (signal-dependent)")
    noise_floor: float = Field(0.02, ge=0, le=1, description="hand noise std of any non-zero command")
    choice_s: float = Field(0.4, ge=0, le=3, description="reaction time of a mode press or a gripper toggle")
    dead_zone_m: float = Field(0.004, ge=0, le=0.1, description="tool errors below this are not corrected")
    horizon_s: float = Field(0.35, gt=0, le=5, description="how far ahead an input's effect is judged (the "
                             "person: until its next correction; the oracle: 0.6 s of exact rollout)")
    explore: float = Field(0.3, ge=0, le=1, description="while practising: the share of corrections that try "
                                                        "another input to see what it does")
    axes: int | None = Field(None, ge=1, le=6, description="input axes (default: what the controller reads)")
    directions: int = Field(16, ge=4, le=64, description="candidate directions for a 2-axis input")
    turn_weight: float = Field(0.06, ge=0, description="metres of error one radian of orientation error counts as")
    align_tolerance: float = Field(0.5, ge=0, le=3, description="lining up for a grasp: orientation errors below "
                                                                 "this (rad) look aligned")
    turn_tolerance: float = Field(0.25, ge=0, le=3, description="a waypoint that turns the tool (a pour's tilt): "
                                                                "orientation errors below this (rad) look done")
    near_factor: float = Field(3.0, ge=1, le=20, description="stuck within this many tolerances: take it as there")
    patience_s: float = Field(1.5, gt=0, le=30, description="how long to try before taking a near waypoint as there")
    settle_s: float = Field(0.7, ge=0, le=5, description="how long the gripper is watched closing or opening")
    tries: int = Field(3, ge=1, le=10, description="grasps before giving up")
    # the oracle's own
    judge: Literal["rollout", "linear"] = Field("rollout", description="oracle: follow the previewed motion over "
                                                "the horizon (rollout), or extrapolate this step's velocity")
    pour_care: float = Field(0.5, gt=0, le=1, description="oracle: a pour's waypoints are judged within this "
                                                           "fraction of their tolerance")
    stall_s: float = Field(1.5, gt=0, le=30, description="oracle, dead-man's handle: let go after no progress "
                                                          "this long")

    @model_validator(mode="before")
    @classmethod
    def _preset(cls, data):  # type: ignore[no-untyped-def]
        if isinstance(data, dict):
            return {**PRESETS.get(str(data.get("preset", "practised")), {}), **data}
        return data
