"""The control space's geometry, apart from any person: the properties the latent-actions literature asks of a
stick-to-robot map (Losey et al. 2021, "Learning latent actions to control assistive robots"; the LILA paper's
consistency), measured from the controller's own commands at a state.

At each state the stick is probed in ``DIRECTIONS`` directions at the deflections ``MAGNITUDES``; each input's
command (from rest, before the safety filter: the map itself) becomes the tool's twist through the arm's
Jacobian, rotations weighted as everywhere in the inspection (0.1 m per rad). From those twists:

- **reversibility**: the median cosine between the twists of u and −u (at ``PROBE``); −1: the opposite input
  undoes the motion exactly;
- **scaling**: the share of directions whose twist grows with the deflection at every step;
- **alignment**: the best single direction's cosine with the motion the task needs next (the scene's waypoint);
  **alignment_turn_deg**: how far that best direction moves around the stick between neighbouring states;
- **consistency** (between neighbouring states of one path): the median cosine between the twists of the same
  input; 1: an input does the same thing a moment later;
- **linearity**: the R² of one linear stick-to-twist map fitted over ``STRETCH_S`` of a path's states: how well
  a fixed rule "this input moves the tool that way" describes a stretch of the task;
- **span**: the second singular value over the first of the state's linear stick-to-twist fit (at ``PROBE``): 1
  when the stick's two axes move the tool equally fast in perpendicular directions, 0 when every input moves it
  along one line (a second axis that adds nothing a person could steer with);
- **evenness**: the slowest direction's twist over the fastest's at full deflection (1: every direction as
  fast); **speed**: the median direction's weighted twist at full deflection (m/s), the pace a full push gives;
- **stick_coverage** (of the model, per task): the share of the stick's range whose latents the training
  produced (:func:`stick_coverage`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lila_core import InputFrame, RobotState

from .controlspace import WEIGHTS, rotation_error

DIRECTIONS = 16
MAGNITUDES = (0.2, 0.4, 0.6, 0.8, 1.0)
PROBE = 0.6  # the deflection reversibility, alignment and consistency compare at
STRETCH_S = 2.0
_STILL = 1e-6  # m/s: a twist slower than this has no direction


def probe_inputs(axes: int) -> np.ndarray:
    """(directions, magnitudes, axes) stick inputs: ``DIRECTIONS`` around a 2-axis stick (one axis: both ways),
    further axes at zero."""
    if axes == 1:
        unit = np.array([[1.0], [-1.0]])
    else:
        angles = 2 * math.pi * np.arange(DIRECTIONS) / DIRECTIONS
        unit = np.zeros((DIRECTIONS, axes))
        unit[:, 0], unit[:, 1] = np.cos(angles), np.sin(angles)
    return unit[:, None, :] * np.asarray(MAGNITUDES)[None, :, None]


def jacobian(robot, q: np.ndarray, h: float = 1e-6) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The robot's 6×n tool Jacobian, or, from a robot that gives none (the 2-D cross), its forward kinematics'
    finite differences (linear, then angular as a rotation vector)."""
    J = robot.jacobian(q)
    if J is not None:
        return np.asarray(J, dtype=float)
    p0, cols = robot.forward(q), []
    for i in range(len(q)):
        p1 = robot.forward(q + h * np.eye(len(q))[i])
        cols.append(np.concatenate([(p1[:3] - p0[:3]) / h, rotation_error(p0[3:7], tuple(p1[3:7])) / h]))
    return np.stack(cols, axis=1)


def twists(robot, controller, grounded, state: RobotState, held: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The weighted tool twist (…, 6) each input of ``held`` (…, axes) commands at ``state``."""
    flat = held.reshape(-1, held.shape[-1])
    commands = controller.preview_each([state] * len(flat), [InputFrame(axes=tuple(map(float, u))) for u in flat],
                                       grounded)
    J = jacobian(robot, np.asarray(state.q, dtype=float))
    v = np.stack([np.zeros(len(state.q)) if c.joint_velocity is None or not np.all(np.isfinite(c.joint_velocity))
                  else np.asarray(c.joint_velocity, dtype=float) for c in commands])
    return ((v @ J.T) * WEIGHTS).reshape(*held.shape[:-1], 6)


def _cos(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cosine; NaN where either is still."""
    na, nb = np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1)
    ok = (na > _STILL) & (nb > _STILL)
    out = np.full(na.shape, math.nan)
    out[ok] = np.sum(a[ok] * b[ok], axis=-1) / (na[ok] * nb[ok])
    return out


def _median(x: np.ndarray | list[float]) -> float:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.median(x)) if len(x) else math.nan


@dataclass
class Shape:
    """The geometry at one state; ``consistency`` and ``alignment_turn_deg`` against the path's previous
    measured state, ``linearity`` of the stretch that starts here (NaN where there is none)."""

    reversibility: float
    scaling: float
    alignment: float
    best_direction: float  # rad around the stick
    span: float = math.nan
    evenness: float = math.nan
    speed: float = math.nan
    consistency: float = math.nan
    alignment_turn_deg: float = math.nan
    linearity: float = math.nan


def shape(tw: np.ndarray, need: np.ndarray) -> Shape:
    """The geometry of one state's probe twists (directions, magnitudes, 6) toward the weighted ``need``."""
    k = MAGNITUDES.index(PROBE)
    at = tw[:, k]
    half = len(at) // 2
    reversibility = _median(_cos(at[:half], at[half:2 * half])) if half else math.nan
    norms = np.linalg.norm(tw, axis=-1)
    scaling = float(np.mean(np.all(np.diff(norms, axis=1) > _STILL, axis=1)))
    span, evenness, speed = _spread(at, norms[:, -1])
    toward = _cos(at, np.broadcast_to(need, at.shape))
    if not np.any(np.isfinite(toward)):  # the stick moves nothing here, or nothing is needed: no best direction
        return Shape(reversibility, scaling, math.nan, math.nan, span, evenness, speed)
    best = int(np.argmax(np.where(np.isfinite(toward), toward, -np.inf)))
    return Shape(reversibility, scaling, float(toward[best]), 2 * math.pi * best / len(at), span, evenness, speed)


def _spread(at: np.ndarray, full: np.ndarray) -> tuple[float, float, float]:
    """span, evenness and speed of one state's twists ``at`` (directions, 6) at ``PROBE`` and their norms at full
    deflection ``full`` (directions,); span only for a 2-axis probe (DIRECTIONS inputs)."""
    speed = float(np.median(full))
    if full.max() <= _STILL:  # the stick moves nothing here
        return math.nan, math.nan, speed
    evenness = float(full.min() / full.max())
    if len(at) != DIRECTIONS:
        return math.nan, evenness, speed
    stick = probe_inputs(2)[:, MAGNITUDES.index(PROBE)]
    fit, *_ = np.linalg.lstsq(stick, at, rcond=None)  # (2, 6): the stick's two axes as twists
    sv = np.linalg.svd(fit, compute_uv=False)
    return (float(sv[1] / sv[0]) if sv[0] > _STILL else math.nan), evenness, speed


def along(shapes: list[Shape], probes: list[np.ndarray], steps: list[int], inputs: np.ndarray,
          every_s: float) -> None:
    """Fill in the path-level numbers of one path's measured states (in order; ``steps``: each one's place in
    the path in units of ``every_s``): neighbours are states one unit apart, a stretch ``STRETCH_S`` of them."""
    k = MAGNITUDES.index(PROBE)
    for i in range(1, len(shapes)):
        if steps[i] - steps[i - 1] != 1:
            continue
        shapes[i].consistency = _median(_cos(probes[i][:, k], probes[i - 1][:, k]))
        turn = abs(shapes[i].best_direction - shapes[i - 1].best_direction) % (2 * math.pi)
        shapes[i].alignment_turn_deg = math.degrees(min(turn, 2 * math.pi - turn))
    span = max(2, int(round(STRETCH_S / every_s)) + 1)  # states spanning STRETCH_S, both ends included
    x = inputs.reshape(-1, inputs.shape[-1])
    for i in range(0, len(shapes) - span + 1):
        if steps[i + span - 1] - steps[i] != span - 1:
            continue
        X = np.concatenate([x] * span)
        Y = np.concatenate([p.reshape(-1, 6) for p in probes[i:i + span]])
        fit, *_ = np.linalg.lstsq(X, Y, rcond=None)  # no intercept: a released stick commands nothing
        total = float(np.sum((Y - Y.mean(axis=0)) ** 2))
        if total > _STILL ** 2:
            shapes[i].linearity = 1.0 - float(np.sum((Y - X @ fit) ** 2)) / total


FIELDS = ("reversibility", "consistency", "scaling", "alignment", "alignment_turn_deg", "linearity", "span",
          "evenness", "speed")


def summary(shapes: list[Shape]) -> dict[str, float | None]:
    """The median of each geometry number over states (None where no state has it)."""
    out: dict[str, float | None] = {}
    for name in FIELDS:
        m = _median([getattr(s, name) for s in shapes])
        out[name] = None if math.isnan(m) else m
    return out


def stick_coverage(meta: dict) -> dict[str, float] | None:
    """Per task, the share of the stick's range (its square) that decodes latents where the training put latents
    of that task: elsewhere the stick asks for latents the model never saw. ``lila train`` writes it as
    ``stick_coverage``; a folder from before that has only ``latent_support``, on a stick scaled to it cell for
    cell. None when the model records neither."""
    given = meta.get("stick_coverage")
    if isinstance(given, dict):
        try:
            shares = {str(t): float(v) for t, v in given.items()}
        except (TypeError, ValueError):
            return None
        return shares if all(0.0 <= v <= 1.0 for v in shares.values()) else None  # NaN fails too
    support = meta.get("latent_support")
    if not isinstance(support, dict):
        return None
    try:
        total = int(support["grid"]) ** int(meta["latent_dim"])
        return {str(task): len(set(cells)) / total for task, cells in support["cells"].items()}
    except (KeyError, TypeError, ValueError):
        return None
