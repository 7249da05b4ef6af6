"""The breakfast buffet's objects, built from PyBullet primitives: each one rigid body of several coloured parts
(the basket's handle is green, its body purple)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

BLACK, PURPLE, GREEN, YELLOW, BLUE = [0.1, 0.1, 0.1, 1], [0.5, 0.2, 0.7, 1], [0.2, 0.7, 0.3, 1], [0.95, 0.85, 0.2, 1], \
    [0.25, 0.45, 0.9, 1]
WHITE = [0.95, 0.95, 0.95, 1]


@dataclass
class Part:
    half: tuple[float, float, float] | None = None  # a box
    radius: float | None = None                     # or a sphere
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    color: list = None  # type: ignore[assignment]
    yaw: float = 0.0


def build(sim, parts: list[Part], mass: float, position, yaw: float = 0.0, friction: float = 1.0) -> int:  # type: ignore[no-untyped-def]
    """One rigid body with a compound collision shape (one box or sphere per part, each in its own colour).

    A single body costs the physics a fraction of a multi-link body with fixed joints, and its contacts are the
    same: every part still collides where it stands. The body's frame is the first part's centre.
    """
    origin = np.asarray(parts[0].offset)
    kinds = [sim.GEOM_SPHERE if p.radius is not None else sim.GEOM_BOX for p in parts]
    radii = [p.radius or 0.0 for p in parts]
    halves = [list(p.half) if p.half is not None else [0.0, 0.0, 0.0] for p in parts]
    frames = [list(np.asarray(p.offset) - origin) for p in parts]
    turns = [sim.getQuaternionFromEuler([0, 0, p.yaw]) for p in parts]
    col = sim.createCollisionShapeArray(shapeTypes=kinds, radii=radii, halfExtents=halves,
                                        collisionFramePositions=frames, collisionFrameOrientations=turns)
    vis = sim.createVisualShapeArray(shapeTypes=kinds, radii=radii, halfExtents=halves, visualFramePositions=frames,
                                     visualFrameOrientations=turns, rgbaColors=[p.color for p in parts])
    body = sim.createMultiBody(baseMass=mass, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                               basePosition=list(np.asarray(position) + origin),
                               baseOrientation=sim.getQuaternionFromEuler([0, 0, yaw]))
    # an object at rest sleeps (costs the solver nothing) until something touches it
    sim.changeDynamics(body, -1, lateralFriction=friction, activationState=sim.ACTIVATION_STATE_ENABLE_SLEEPING)
    return body


def ring(radius: float, height: float, thickness: float, color, segments: int = 8, z0: float = 0.0) -> list[Part]:
    """A round container: a floor and ``segments`` wall boxes turned to face the centre."""
    parts = [Part(half=(radius * 0.8, radius * 0.8, thickness / 2), offset=(0, 0, z0 + thickness / 2), color=color)]
    side = 2 * radius * math.tan(math.pi / segments) + thickness
    for k in range(segments):
        a = 2 * math.pi * k / segments
        parts.append(Part(half=(thickness / 2, side / 2, height / 2), yaw=a,
                          offset=(radius * math.cos(a), radius * math.sin(a), z0 + height / 2), color=color))
    return parts


def tray(sim, position) -> int:  # type: ignore[no-untyped-def]
    return build(sim, [Part(half=(0.14, 0.18, 0.01), offset=(0, 0, 0.01), color=BLACK)], 0.0, position)


def basket(sim, position) -> int:  # type: ignore[no-untyped-def]
    hx, hy, h, t = 0.08, 0.1, 0.06, 0.006
    parts = [Part(half=(hx, hy, t / 2), offset=(0, 0, t / 2), color=PURPLE),
             Part(half=(t / 2, hy, h / 2), offset=(hx, 0, h / 2), color=PURPLE),
             Part(half=(t / 2, hy, h / 2), offset=(-hx, 0, h / 2), color=PURPLE),
             Part(half=(hx, t / 2, h / 2), offset=(0, hy, h / 2), color=PURPLE),
             Part(half=(hx, t / 2, h / 2), offset=(0, -hy, h / 2), color=PURPLE),
             ]
    for side in (-1, 1):  # a green handle on each end: two posts and a bar along y, outside the wall
        x = side * (hx + 0.012)
        parts += [Part(half=(0.012, 0.005, 0.005), offset=(side * (hx + 0.006), 0.035, h - 0.005), color=GREEN),
                  Part(half=(0.012, 0.005, 0.005), offset=(side * (hx + 0.006), -0.035, h - 0.005), color=GREEN),
                  Part(half=(0.004, 0.005, 0.012), offset=(x, 0.035, h + 0.008), color=GREEN),
                  Part(half=(0.004, 0.005, 0.012), offset=(x, -0.035, h + 0.008), color=GREEN),
                  Part(half=(0.005, 0.04, 0.004), offset=(x, 0, h + 0.02), color=GREEN)]
    return build(sim, parts, 0.25, position)


def banana(sim, position, yaw: float) -> int:  # type: ignore[no-untyped-def]
    parts = [Part(half=(0.035, 0.016, 0.016), offset=(0, 0, 0.016), color=YELLOW),
             Part(half=(0.02, 0.014, 0.014), offset=(0.05, 0.01, 0.016), color=YELLOW),
             Part(half=(0.02, 0.014, 0.014), offset=(-0.05, 0.01, 0.016), color=YELLOW)]
    return build(sim, parts, 0.12, position, yaw, friction=1.2)


def bowl(sim, position) -> int:  # type: ignore[no-untyped-def]
    return build(sim, ring(0.065, 0.045, 0.008, GREEN), 0.2, position)


def cup(sim, position, radius: float, height: float, color, handle: bool) -> int:  # type: ignore[no-untyped-def]
    parts = ring(radius, height, 0.005, color)
    if handle:  # a plate on the +y side, held from above
        parts.append(Part(half=(0.012, 0.005, 0.03), offset=(0, radius + 0.012, height - 0.03), color=color))
    return build(sim, parts, 0.15 if handle else 0.0, position)  # the coffee cup is heavy: it stands fast


def marbles(sim, center, count: int, radius: float = 0.008) -> list[int]:  # type: ignore[no-untyped-def]
    col = sim.createCollisionShape(sim.GEOM_SPHERE, radius=radius)
    vis = sim.createVisualShape(sim.GEOM_SPHERE, radius=radius, rgbaColor=WHITE)
    out = []
    for k in range(count):
        layer, i = divmod(k, 4)
        dx, dy = [(-1, -1), (1, -1), (-1, 1), (1, 1)][i]
        pos = [center[0] + dx * 0.011, center[1] + dy * 0.011, center[2] + 0.012 + layer * 2.1 * radius]
        body = sim.createMultiBody(0.004, col, vis, basePosition=pos)
        # a little spinning friction, as a real marble has: one spinning in place without it never stops, and
        # keeps the cup or bowl it lies in awake in the simulator (five times the physics of a scene at rest)
        sim.changeDynamics(body, -1, lateralFriction=0.3, rollingFriction=0.0001, spinningFriction=0.0001,
                           activationState=sim.ACTIVATION_STATE_ENABLE_SLEEPING)
        out.append(body)
    return out
