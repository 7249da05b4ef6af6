"""What the simulated person has learned its inputs do: "this input, with the arm like this, moves the tool like
that", fitted to its own observations only.

Each observation is one held input: the arm's posture as seen when the input began, the input, and the tool's
motion seen while it was held (linear velocity and turning rate, world frame). A prediction is locally weighted
regression over those observations (Atkeson, Moore & Schaal 1997, Artif. Intell. Rev. 11:11–73): observations are
weighted by how near their posture and their input are to the ones asked about, and a model linear in the input
is fitted around it, so what an input does may change smoothly from one posture to another and be anything but
linear across inputs (a dead-man's handle, a decoder). Observations are kept apart by what the console shows (the
mode, and the task an instruction was understood as): the same stick does different things in each.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

Key = tuple[str | None, str | None]  # (mode shown, task understood)


@dataclass
class Experience:
    """Observations under one key: postures (N×d), inputs (N×k), motions (N×6: velocity, turning rate)."""

    x: list[np.ndarray] = field(default_factory=list)
    u: list[np.ndarray] = field(default_factory=list)
    v: list[np.ndarray] = field(default_factory=list)
    _arrays: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def add(self, x: np.ndarray, u: np.ndarray, v: np.ndarray, limit: int) -> None:
        self.x.append(x), self.u.append(u), self.v.append(v)
        if len(self.x) > limit:  # the oldest go first: what it does now matters most
            del self.x[0], self.u[0], self.v[0]
        self._arrays = None

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._arrays is None:
            self._arrays = (np.array(self.x), np.array(self.u), np.array(self.v))
        return self._arrays


class ForwardModel:
    """The person's model of its inputs, learned by practice and kept up to date during the task."""

    def __init__(self, posture_width: float = 0.35, input_width: float = 0.35, limit: int = 6000,
                 ridge: float = 1e-3):
        self.posture_width, self.input_width, self.limit, self.ridge = posture_width, input_width, limit, ridge
        self.memory: dict[Key, Experience] = {}
        #: what a press of `mode` was seen to do: mode shown before -> after
        self.presses: dict[str | None, str | None] = {}

    def observe(self, key: Key, x: np.ndarray, u: np.ndarray, v: np.ndarray) -> None:
        self.memory.setdefault(key, Experience()).add(np.asarray(x, float), np.asarray(u, float),
                                                      np.asarray(v, float), self.limit)

    def count(self, key: Key) -> int:
        return len(self.memory[key].x) if key in self.memory else 0

    def predict(self, key: Key, x: np.ndarray, inputs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(C×6 predicted motion, C support) for C inputs at posture ``x``. The support is the weight of the
        observations the prediction rests on (0: never seen anything like it; the prediction is then zero).
        Where the near postures hold too little, wider ones are asked (as a person generalises)."""
        inputs = np.atleast_2d(np.asarray(inputs, dtype=float))
        c = len(inputs)
        out, support = np.zeros((c, 6)), np.zeros(c)
        if key not in self.memory:
            return out, support
        xs, us, vs = self.memory[key].arrays()
        d2 = np.sum((xs - np.asarray(x, float)) ** 2, axis=1)
        du = inputs[:, None, :] - us[None, :, :]  # C×N×k
        wu = np.exp(-0.5 * np.sum(du ** 2, axis=2) / self.input_width ** 2)
        todo = np.ones(c, dtype=bool)
        for scale in (1.0, 2.0, 4.0):
            w = wu * np.exp(-0.5 * d2 / (scale * self.posture_width) ** 2)[None, :]
            s = w.sum(axis=1)
            take = todo & (s >= 2.0)
            if scale == 4.0:
                take = todo & (s >= 0.3)
            if take.any():
                out[take] = self._fit(w[take], -du[take], vs)
                support[take] = s[take]
                todo &= ~take
            if not todo.any():
                break
        return out, support

    def _fit(self, w: np.ndarray, du: np.ndarray, vs: np.ndarray) -> np.ndarray:
        """Weighted least squares of motion on [1, input offset], per asked input; the intercept is the motion at
        the asked input itself."""
        f = np.concatenate([np.ones(du.shape[:2] + (1,)), du], axis=2)  # C×N×(k+1)
        a = np.einsum("cn,cni,cnj->cij", w, f, f)
        a += self.ridge * np.eye(f.shape[2])[None] * np.maximum(1.0, w.sum(axis=1))[:, None, None]
        a[:, 0, 0] -= self.ridge * np.maximum(1.0, w.sum(axis=1))  # the intercept is not shrunk
        b = np.einsum("cn,cni,nj->cij", w, f, vs)
        return np.linalg.solve(a + 1e-9 * np.eye(f.shape[2])[None], b)[:, 0, :]

    # what the study keeps between a person's practice and its episodes
    def state(self) -> dict:
        return {"memory": {k: (np.array(e.x), np.array(e.u), np.array(e.v)) for k, e in self.memory.items()},
                "presses": dict(self.presses)}

    def load(self, state: dict) -> None:
        self.memory = {}
        for key, (xs, us, vs) in state["memory"].items():
            e = self.memory.setdefault(tuple(key), Experience())
            e.x, e.u, e.v = list(xs), list(us), list(vs)
        self.presses = dict(state["presses"])
