"""The one safety filter every command passes, whatever produced it.

Rules (docs/safety.md): uniform joint-speed scaling to ``speed_scale`` × datasheet (and
``max_joint_speed``), end-effector speed through the Jacobian, an acceleration ramp so every stop is a ramp,
braking before joint limits, stale input, non-finite values and ``stop`` latched until ``reset``, controller
faults. The filter reads time from an injectable clock, so each rule is testable without sleeping.
"""
from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .inputs import InputFrame
from .robot import Command, RobotLimits, RobotState

log = logging.getLogger("lila.safety")


class SafetyConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    speed_scale: float = Field(0.5, gt=0, le=1, description="fraction of the datasheet joint speed allowed")
    max_joint_speed: float | None = Field(None, gt=0, description="absolute cap on every joint speed")
    max_ee_speed: float = Field(0.25, gt=0, le=1.0, description="end-effector linear speed, m/s")
    max_ee_angular_speed: float = Field(0.5, gt=0, le=3.0, description="end-effector angular speed, rad/s")
    max_joint_accel: float = Field(5.0, gt=0, le=50, description="joint acceleration, rad/s²")
    joint_limit_margin: float = Field(0.1, ge=0, le=0.5, description="no motion toward a limit closer than this")
    input_timeout_s: float = Field(0.1, gt=0, le=5, description="no fresh frame for this long stops the robot")
    require_enable: bool = Field(False, description="move only while frames carry the 'enable' event")


@dataclass
class Filtered:
    command: Command  # joint_velocity always set, finite and within every limit
    events: list[str]


def _finite(x: np.ndarray | None) -> bool:
    return x is None or bool(np.all(np.isfinite(x)))


class SafetyFilter:
    def __init__(self, config: SafetyConfig, limits: RobotLimits, period: float,
                 clock: Callable[[], float], teleports: bool = True):
        self.config = config
        self.limits = limits
        self.period = period
        self.clock = clock
        n = len(limits.dq_max)
        self.dof = n
        cap = config.speed_scale * np.asarray(limits.dq_max, dtype=float)
        if config.max_joint_speed is not None:
            cap = np.minimum(cap, config.max_joint_speed)
        self.speed_cap = cap
        #: the filter's acceleration: its own limit, or the arm's when that is lower (RobotLimits.ddq_max)
        self.accel = min(config.max_joint_accel, limits.ddq_max or config.max_joint_accel)
        self.dv_max = self.accel * period
        self.previous = np.zeros(n)
        self.last_input_t: float | None = None
        self.latched: str | None = None  # "stop" or "nonfinite", until a reset event
        self.disconnected = False
        self.enabled = not config.require_enable
        self._display_enable_said = False  # a display's 'enable' is ignored, and said once
        self.teleports = teleports  # a reset puts the robot at rest at once (a simulator), or it does not

    def reset(self) -> None:
        """Clear latches (the ``reset`` event); a robot that teleports home starts from rest, one that cannot
        keeps ramping from where its motion is."""
        self.latched = None
        if self.teleports:
            self.previous = np.zeros(self.dof)

    def note_input(self, frame: InputFrame | None, disconnected: bool = False) -> None:
        """Record what the device gave this step: freshness, stop/reset, non-finite axes."""
        self.disconnected = disconnected
        if frame is None:
            return
        if "reset" in frame.events:
            self.reset()
        if "stop" in frame.events:
            self.latched = "stop"
        if not all(np.isfinite(a) for a in frame.axes):
            self.latched = "nonfinite"
        self.enabled = (not self.config.require_enable) or "enable" in frame.events
        self.last_input_t = self.clock()

    def note_events(self, events: frozenset[str]) -> None:
        """Events that came without a frame (a display's buttons): ``reset`` and ``stop`` act as from a device;
        they say nothing about the device's freshness. ``enable`` is ignored (logged once): the dead-man switch
        is the person's hand on their own device, and a page left open, or a script holding its link, must never
        hold it down for them."""
        if "reset" in events:
            self.reset()
        if "stop" in events:
            self.latched = "stop"
        if "enable" in events and not self._display_enable_said:
            self._display_enable_said = True
            log.warning("a display sent 'enable': ignored, only the input device's own frames release the "
                        "dead-man switch (safety.require_enable)")

    def note_nonfinite(self) -> None:
        """Latch on a non-finite value found upstream (an embedding, a model output)."""
        self.latched = "nonfinite"

    def note_robot_fault(self) -> None:
        """Latch on the robot's own stop (a reflex, a limit it enforces): commands are zero until a reset."""
        self.latched = "robot_fault"

    def filter(self, command: Command | None, state: RobotState) -> Filtered:
        """Make ``command`` safe; ``None`` means the controller faulted this step."""
        events: list[str] = []
        jac = self._jacobian(state, events)  # once per step: the speed rule and twist commands share it
        target = self._target(command, jac, events)
        if "kinematics_fault" in events:
            target = np.zeros(self.dof)  # no trustworthy end-effector speed: the conservative choice is to stop
        if self.latched:
            events.append(self.latched)
            target = np.zeros(self.dof)
        if self.disconnected:
            events.append("input_disconnected")
        if self.last_input_t is None or self.clock() - self.last_input_t > self.config.input_timeout_s:
            events.append("stale_input")
            target = np.zeros(self.dof)
        elif not self.enabled:
            events.append("not_enabled")
            target = np.zeros(self.dof)
        q = np.asarray(state.q, dtype=float)
        q_ok = q.shape == (self.dof,) and bool(np.all(np.isfinite(q)))
        if not q_ok:  # a robot that reports nonsense is stopped like any other non-finite value
            self.latched = "nonfinite"
            if "nonfinite" not in events:
                events.append("nonfinite")
            target = np.zeros(self.dof)
        if q_ok:
            target = self._brake_before_limits(target, q, events)
        target = self._feasible(target, q if q_ok else None, jac, events)
        out = self._ramp(target, self._feasible(self.previous, q if q_ok else None, jac, []), events)
        self.previous = out
        gripper = None if self.latched or command is None else command.gripper
        return Filtered(Command(joint_velocity=out, gripper=gripper), events)

    def _target(self, command: Command | None, jac: np.ndarray | None, events: list[str]) -> np.ndarray:
        zero = np.zeros(self.dof)
        if command is None:
            events.append("controller_fault")
            return zero
        if not (_finite(command.joint_velocity) and _finite(command.ee_twist)):
            self.latched = "nonfinite"
            return zero
        v = command.joint_velocity
        if v is None and command.ee_twist is not None:
            v = self._twist_to_joints(np.asarray(command.ee_twist, dtype=float), jac)
        if v is None:
            events.append("controller_fault")
            return zero
        v = np.asarray(v, dtype=float).reshape(-1)
        if v.shape != (self.dof,) or not np.all(np.isfinite(v)):
            events.append("controller_fault")
            return zero
        return v

    @staticmethod
    def _twist_to_joints(twist: np.ndarray, jac: np.ndarray | None) -> np.ndarray | None:
        if jac is None or twist.shape != (6,):
            return None
        damping = 1e-3
        return jac.T @ np.linalg.solve(jac @ jac.T + damping * np.eye(6), twist)

    def _jacobian(self, state: RobotState, events: list[str]) -> np.ndarray | None:
        """The robot's Jacobian; one that raises or is not a finite 6×n matrix is a ``kinematics_fault``."""
        if self.limits.jacobian is None:
            return None
        try:
            jac = np.asarray(self.limits.jacobian(state), dtype=float)
        except Exception:
            events.append("kinematics_fault")
            return None
        if jac.shape != (6, self.dof) or not np.all(np.isfinite(jac)):
            events.append("kinematics_fault")
            return None
        return jac

    def _brake_before_limits(self, v: np.ndarray, q: np.ndarray, events: list[str]) -> np.ndarray:
        """Cap speed toward a limit so the ramp can stop the joint at the margin.

        A joint with no room left stops (the others keep moving); otherwise the vector is scaled uniformly,
        like the speed limit, so the direction of motion is kept. ``joint_limit`` is said only where a limit
        holds the arm back: a joint stopped, or a cap tighter than the speed limit's own scaling (a fast
        command far from every limit is the speed limit's, not a joint's at its limit).
        """
        margin = self.config.joint_limit_margin
        a, dt = self.accel, self.period
        room = np.where(v > 0, np.asarray(self.limits.q_max) - margin - q, q - np.asarray(self.limits.q_min) - margin)
        r = np.maximum(room, 0.0)
        # the largest speed from which decelerating by a·dt per step stops within the room left
        cap = np.maximum(-a * dt / 2 + np.sqrt((a * dt / 2) ** 2 + 2 * a * r) - a * dt, 0.0)
        out = np.where((cap <= 1e-12) & (v != 0), 0.0, v)
        moving = out != 0
        ratio = float(np.max(np.abs(out[moving]) / cap[moving])) if np.any(moving) else 0.0
        stopped = bool(np.any(out != v))
        speed = float(np.max(np.abs(out) / self.speed_cap)) if out.size else 0.0
        if ratio > 1.0:
            out = out / ratio
        if stopped or ratio > max(1.0, speed):
            events.append("joint_limit")
        return out

    def _hard_limits(self, v: np.ndarray, q: np.ndarray) -> np.ndarray:
        margin = self.config.joint_limit_margin
        near_up = q >= np.asarray(self.limits.q_max) - margin
        near_down = q <= np.asarray(self.limits.q_min) + margin
        v = v.copy()
        v[near_up & (v > 0)] = 0.0
        v[near_down & (v < 0)] = 0.0
        return v

    def _scale_speed(self, v: np.ndarray, events: list[str]) -> np.ndarray:
        ratio = float(np.max(np.abs(v) / self.speed_cap)) if v.size else 0.0
        if ratio > 1.0:
            events.append("speed_limit")
            return v / ratio
        return v

    def _scale_ee(self, v: np.ndarray, jac: np.ndarray | None, events: list[str]) -> np.ndarray:
        if jac is None:
            return v
        twist = jac @ v
        ratio = max(np.linalg.norm(twist[:3]) / self.config.max_ee_speed,
                    np.linalg.norm(twist[3:]) / self.config.max_ee_angular_speed)
        if ratio > 1.0:
            events.append("ee_speed_limit")
            return v / ratio
        return v

    def _feasible(self, v: np.ndarray, q: np.ndarray | None, jac: np.ndarray | None,
                  events: list[str]) -> np.ndarray:
        """``v`` brought into the set of velocities that meet the position margin, the joint-speed and the
        end-effector-speed rules at this state (zero toward a near limit, then uniform scaling). The set is convex
        and holds zero, so every blend of two of its points is in it too (what ``_ramp`` relies on)."""
        if q is not None:
            v = self._hard_limits(v, q)
        return self._scale_ee(self._scale_speed(v, events), jac, events)

    def _ramp(self, target: np.ndarray, base: np.ndarray, events: list[str]) -> np.ndarray:
        """Move from ``base`` (the previous output, made feasible here) toward ``target`` (feasible) as far as
        the acceleration limit allows from the previous output: the result meets every rule at once.

        Only when the state jumped so far that the previous output is more than one acceleration step outside
        the rules (a teleport, an inconsistent robot) does the result break the acceleration limit: the other
        rules keep the arm off its limits and below its speeds, and win.
        """
        gap = np.abs(base - self.previous)
        budget = self.dv_max - gap
        if np.any(budget < -1e-12):
            events.append("accel_limit")
            return base
        step = target - base
        moving = np.abs(step) > 1e-15
        s = float(np.min(np.maximum(budget[moving], 0.0) / np.abs(step[moving]))) if np.any(moving) else 1.0
        if s < 1.0:
            events.append("accel_limit")
            return base + s * step
        return target
