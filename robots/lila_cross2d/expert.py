"""A scripted expert for the cross: straight to the goal (style ``il``), or with the back-and-forth "sweeping"
segments of the paper's appendix (styles ``lila`` and ``paper`` alike: reach part way, back off toward the centre,
reach again)."""
from __future__ import annotations

import numpy as np

from lila_core import Command, RobotState


class CrossExpert:
    def __init__(self, goal: np.ndarray, style: str, rng: np.random.Generator, radius: float):
        self.speed = float(rng.uniform(0.25, 0.45))
        self.radius = radius
        if style in ("lila", "paper"):
            out = float(rng.uniform(0.45, 0.75))
            back = float(rng.uniform(0.0, 0.25))
            self.waypoints = [goal * out, goal * back, goal * float(rng.uniform(0.55, 0.85)), goal * back * 0.5,
                              goal]
        else:
            self.waypoints = [goal]
        self.waypoints = [w + rng.normal(0, 0.02, 2) * (i < len(self.waypoints) - 1)
                          for i, w in enumerate(self.waypoints)]
        self.index = 0

    def act(self, state: RobotState) -> Command | None:
        """The next velocity command, or None when the last waypoint is reached."""
        p = state.q[:2]
        while self.index < len(self.waypoints):
            delta = self.waypoints[self.index] - p
            tol = self.radius * 0.3 if self.index == len(self.waypoints) - 1 else 0.03
            if np.linalg.norm(delta) > tol:
                break
            self.index += 1
        if self.index >= len(self.waypoints):
            return None
        dist = float(np.linalg.norm(delta))
        speed = min(self.speed, 2.0 * dist + 0.05)  # slow down on arrival, like a person's hand
        return Command(joint_velocity=delta / max(dist, 1e-9) * speed)
