"""What the simulated person has learned its inputs do: "this input, with the arm like this, moves the tool like
that", fitted to its own observations only.

Each observation is one held input: the arm's posture as seen when the input began, the input, and the tool's
motion seen while it was held (linear velocity and turning rate, world frame). A prediction is what the input does
on the whole (a fit over all of its observations, linear in the input and in its size) corrected by what it was
seen to do near this posture and this input: locally weighted regression (Atkeson, Moore & Schaal 1997, Artif.
Intell. Rev. 11:11–73) of the fit's errors, weighted by how near each observation's posture and input are
(postures twice or four times as far are asked where the near ones hold too few). So
what an input does may change from one posture to another and be anything but linear across inputs (a decoder).
Observations are kept apart by what the console shows (the mode, and the task an instruction was understood as):
the same stick does different things in each.
"""
from __future__ import annotations

import numpy as np

Key = tuple[str | None, str | None]  # (mode shown, task understood)
SHRINK = 0.5  # near observations' weight at which the local correction counts half
ENOUGH = 2.0  # near observations' weight that is enough to go on, before wider postures are asked
WIDER = (1.0, 2.0, 4.0)


def features(u: np.ndarray) -> np.ndarray:
    """[1, u, |u|]: a motion linear in the input, and one that only its size sets (a dead-man's handle)."""
    return np.concatenate([np.ones((len(u), 1)), u, np.linalg.norm(u, axis=1, keepdims=True)], axis=1)


class Experience:
    """Observations under one key: postures (N×d), inputs (N×k), motions (N×6: velocity, turning rate), and each
    input's index among the distinct inputs held (a person holds a few stick positions again and again, so a
    prediction weighs the distinct inputs, not every observation)."""

    def __init__(self, limit: int, x: np.ndarray | None = None, u: np.ndarray | None = None,
                 v: np.ndarray | None = None):
        self.limit = limit
        self._new: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.inputs: dict[tuple[float, ...], int] = {}
        self._distinct = np.zeros((0, 0))  # the inputs' table as an array, rebuilt when an input is new
        self._x, self._u, self._v = (np.asarray(a, dtype=float) for a in (x, u, v)) if x is not None else (None,) * 3
        self._codes = None if u is None else np.array([self._code(row) for row in self._u], dtype=int)
        self._fit: tuple[np.ndarray, np.ndarray] | None = None

    def _code(self, u: np.ndarray) -> int:
        return self.inputs.setdefault(tuple(float(a) for a in u), len(self.inputs))

    def add(self, x: np.ndarray, u: np.ndarray, v: np.ndarray) -> None:
        self._new.append((x, u, v))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._new:
            xs, us, vs = (np.array(a) for a in zip(*self._new))
            codes = np.array([self._code(row) for row in us], dtype=int)
            if self._x is not None:
                xs, us, vs = (np.concatenate([a, b]) for a, b in ((self._x, xs), (self._u, us), (self._v, vs)))
                codes = np.concatenate([self._codes, codes])
            keep = slice(max(0, len(xs) - self.limit), None)  # the oldest go first: what it does now matters most
            self._x, self._u, self._v, self._codes = xs[keep], us[keep], vs[keep], codes[keep]
            self._new, self._fit = [], None
        return self._x, self._u, self._v

    def codes(self) -> tuple[np.ndarray, np.ndarray]:
        """(each observation's distinct-input index, the distinct inputs J×k)."""
        self.arrays()
        if len(self._distinct) != len(self.inputs):  # a new input was held: only then is the table rebuilt
            self._distinct = np.array(list(self.inputs))
        return self._codes, self._distinct

    def fit(self, ridge: float) -> tuple[np.ndarray, np.ndarray]:
        """(coefficients of motion on the input's features, each observation's error under them)."""
        _, us, vs = self.arrays()
        if self._fit is None:
            f = features(us)
            coef = np.linalg.solve(f.T @ f + ridge * len(f) * np.eye(f.shape[1]), f.T @ vs)
            self._fit = (coef, vs - f @ coef)
        return self._fit


class ForwardModel:
    """The person's model of its inputs, learned by practice and kept up to date during the task."""

    def __init__(self, posture_width: float = 0.3, input_width: float = 0.3, limit: int = 6000,
                 ridge: float = 1e-4):
        self.posture_width, self.input_width, self.limit, self.ridge = posture_width, input_width, limit, ridge
        self.memory: dict[Key, Experience] = {}
        #: what a press of `mode` was seen to do: mode shown before -> after
        self.presses: dict[str | None, str | None] = {}

    def observe(self, key: Key, x: np.ndarray, u: np.ndarray, v: np.ndarray) -> None:
        self.memory.setdefault(key, Experience(self.limit)).add(np.asarray(x, float), np.asarray(u, float),
                                                                np.asarray(v, float))

    def predict(self, key: Key, x: np.ndarray, inputs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(C×6 predicted motion, C support) for C inputs at posture ``x``. The support is the weight of the near
        observations plus up to one for the whole fit (0, and no prediction: nothing seen under this key)."""
        inputs = np.atleast_2d(np.asarray(inputs, dtype=float))
        if key not in self.memory:
            return np.zeros((len(inputs), 6)), np.zeros(len(inputs))
        e = self.memory[key]
        xs, _, _ = e.arrays()
        coef, residual = e.fit(self.ridge)
        codes, distinct = e.codes()
        d2 = np.sum((xs - np.asarray(x, float)) ** 2, axis=1)
        near = np.exp(-0.5 * np.sum((inputs[:, None, :] - distinct[None, :, :]) ** 2, axis=2) / self.input_width ** 2)
        local, support = np.zeros((len(inputs), 6)), np.zeros(len(inputs))
        todo = np.ones(len(inputs), dtype=bool)
        for scale in WIDER:  # the nearest postures that hold enough observations (as a person generalises)
            wx = np.exp(-0.5 * d2 / (scale * self.posture_width) ** 2)
            # each distinct input's posture-weighted sums: a Gaussian over inputs then weighs these
            weight = np.bincount(codes, wx, minlength=len(distinct))
            moved = np.stack([np.bincount(codes, wx * residual[:, j], minlength=len(distinct)) for j in range(6)], 1)
            w = near[todo]
            s = w @ weight
            take = s >= ENOUGH if scale != WIDER[-1] else np.ones(len(s), dtype=bool)
            rows = np.flatnonzero(todo)[take]
            local[rows] = (w[take] @ moved) / (s[take] + SHRINK)[:, None]
            support[rows] = s[take]
            todo[rows] = False
            if not todo.any():
                break
        return features(inputs) @ coef + local, support + len(xs) / (len(xs) + SHRINK)

    # what the study keeps between a person's practice and its episodes
    def state(self) -> dict:
        return {"memory": {k: e.arrays() for k, e in self.memory.items()}, "presses": dict(self.presses)}

    def load(self, state: dict) -> None:
        self.memory = {tuple(key): Experience(self.limit, xs, us, vs) for key, (xs, us, vs) in state["memory"].items()}
        self.presses = dict(state["presses"])
