"""Where the stick sends the decoder: onto the latents training produced, per task, without extrapolating.

The paper's mapping scales each stick axis to the 95th percentile of |z| over all tasks. When a task's latents
fill a thin or one-sided region that puts much of the stick on latents the decoder never saw. The ``range`` map
(a 2-D latent only) instead whitens each task's latents about the origin (so the stick's centre stays z = 0, a
stop) and then, per stick direction, reaches the median radius of that task's latents in that direction
(linearly between the 16 directions' centres), and not at all at a direction where training put almost none.
The median because a latent's radius grows with the window's length as well as the motion's speed: full
deflection then decodes the typical demonstrated motion over the average window (which is what ``velocity``
converts), where the latents are dense; their 95th percentile is a long window's fast motion, where they are
sparse (docs/results.md has the coverage for each choice). A decoder odd in z (``lila-odd``) has seen −z
wherever it saw z, so its latents are mirrored first.

The map is written into model.json as ``stick_map``; a folder without one decodes by ``latent_scale``.
"""
from __future__ import annotations

import numpy as np

from lila_core import LilaError

#: stick directions the reach is estimated in; a sector with under SECTOR_SHARE of the task's latents reaches 0
SECTORS, SECTOR_SHARE, REACH_QUANTILE = 16, 0.01, 0.5
#: the one entry of a model without language, which cannot tell tasks apart: its latents pooled
ANY = "*"


def fit(z: np.ndarray, tasks: np.ndarray, odd: bool) -> dict:
    """The ``range`` map of 2-D latents ``z`` (N, 2), their tasks (N,; all ANY for a model without language) and
    whether the decoder is odd in z."""
    if z.ndim != 2 or z.shape[1] != 2:
        raise LilaError("the range stick map needs a 2-D latent")
    out: dict[str, dict] = {}
    for task in sorted(set(tasks.tolist())):
        mine = z[tasks == task].astype(np.float64)
        if odd:
            mine = np.concatenate([mine, -mine])
        second = mine.T @ mine / len(mine)  # about the origin: the stick's centre must stay z = 0
        vals, vecs = np.linalg.eigh(second)
        vals, vecs = np.maximum(vals[::-1], 1e-12), vecs[:, ::-1]  # the major axis on the stick's x
        vecs = vecs * np.sign(vecs[np.argmax(np.abs(vecs), axis=0), [0, 1]])  # each axis's largest part positive
        unwhiten = vecs * np.sqrt(vals)  # whitened -> latent
        w = mine @ np.linalg.inv(unwhiten).T
        radius, angle = np.hypot(w[:, 0], w[:, 1]), np.arctan2(w[:, 1], w[:, 0])
        sector = np.floor((angle + np.pi) / (2 * np.pi) * SECTORS).astype(int) % SECTORS
        reach = []
        for k in range(SECTORS):
            inside = radius[sector == k]
            reach.append(float(np.quantile(inside, REACH_QUANTILE)) if len(inside) >= SECTOR_SHARE * len(w) else 0.0)
        out[str(task)] = {"unwhiten": unwhiten.tolist(), "reach": reach}
    return {"kind": "range", "sectors": SECTORS, "tasks": out}


class StickMap:
    """A folder's ``stick_map`` read back: stick positions in [-1, 1]² to latents, for one task per row."""

    def __init__(self, data: dict):
        try:
            if data["kind"] != "range":
                raise ValueError(f"kind {data['kind']!r}")
            self.sectors = int(data["sectors"])
            if self.sectors < 1 or not isinstance(data["tasks"], dict):
                raise ValueError("sectors must be ≥ 1 and tasks a mapping")
            self.tasks = {str(t): (np.asarray(v["unwhiten"], dtype=np.float64).reshape(2, 2),
                                   np.asarray(v["reach"], dtype=np.float64).reshape(self.sectors))
                          for t, v in data["tasks"].items()}
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise LilaError(f"model.json: malformed stick_map ({exc})") from None
        if not self.tasks or not all(np.all(np.isfinite(u)) and np.all(np.isfinite(r)) and np.all(r >= 0)
                                     for u, r in self.tasks.values()):
            raise LilaError("model.json: stick_map needs finite, non-negative values for at least one task")

    def _reach(self, reach: np.ndarray, angle: np.ndarray) -> np.ndarray:
        """The reach at each angle, linear between sector centres (around the circle)."""
        pos = (angle + np.pi) / (2 * np.pi) * self.sectors - 0.5
        lo = np.floor(pos).astype(int)
        t = pos - lo
        return (1 - t) * reach[lo % self.sectors] + t * reach[(lo + 1) % self.sectors]

    def latents(self, u: np.ndarray, tasks: list[str]) -> np.ndarray:
        """Stick rows ``u`` (B, 2) to latents: |u| (clipped to 1) of the reach in u's direction, un-whitened."""
        u = np.atleast_2d(np.asarray(u, dtype=np.float64))[:, :2]
        rho = np.minimum(np.hypot(u[:, 0], u[:, 1]), 1.0)
        angle = np.arctan2(u[:, 1], u[:, 0])
        out = np.zeros_like(u)
        for task in set(tasks):
            key = task if task in self.tasks else ANY
            if key not in self.tasks:
                raise LilaError(f"the stick map has no task {task!r}")
            rows = np.array([t == task for t in tasks])
            unwhiten, reach = self.tasks[key]
            r = rho[rows] * self._reach(reach, angle[rows])
            w = np.stack([r * np.cos(angle[rows]), r * np.sin(angle[rows])], axis=1)
            out[rows] = w @ unwhiten.T
        return out.astype(np.float32)
