"""What the simulated person has learned its inputs do: "this input, with the arm like this, moves the tool like
that", fitted to its own observations only.

Each observation is one held input: the arm's posture as seen when the input began, the input, the task it was
doing (as the console understood it, else its own), and the tool's motion seen while it was held (linear velocity
and turning rate). A prediction is what the input does on the whole (a fit over all of its observations, linear
in the input and in its size, with the task a feature: a shared part and a part of each task's own) corrected by
what it was seen to do near this posture and this input: locally weighted regression (Atkeson, Moore & Schaal
1997, Artif. Intell. Rev. 11:11–73) of the fit's errors, weighted by how near each observation's posture and input
are, and whether it came from the same task (postures twice or four times as far are asked where the near ones
hold too few). So what an input does may change from one posture to another and be anything but linear across
inputs (a decoder), and what was learned on one task is a first guess on another.

Experience is kept apart by the mode the console shows alone (the same stick does different things in each), and
the motion is modelled in each of a few frames a person could think in: the world's, the hand's, and one anchored
on the object it is reaching for or carrying to (``FRAMES``). Which frame it predicts with is its own choice:
the one whose predictions of its next observations, made before it saw them, were best (prequential error).
"""
from __future__ import annotations

import numpy as np

Key = tuple[str | None, str | None]  # (mode shown, task)
SHRINK = 0.5  # near observations' weight at which the local correction counts half
ENOUGH = 2.0  # near observations' weight that is enough to go on, before wider postures are asked
WIDER = (1.0, 2.0, 4.0)
#: the frames an input's motion is modelled in (each a rotation, world from frame, given with every observation)
FRAMES = ("world", "hand", "object")
#: how much an observation made on another task counts beside one of the same task, in the local correction
OTHER_TASK = 0.3
#: how much more a task's own part of the fit is held back than the shared part: where the tasks agree the shared
#: part says it all (and carries to a task not yet seen), where they differ each task's own part takes the rest
OWN_RIDGE = 100.0
#: held-out predictions before the person trusts its comparison of frames (until then: the world's)
JUDGED = 10
#: metres per second one radian per second of turning counts as, in a prediction's error
TURN_M = 0.06
#: another frame replaces the world's only when its held-out error is below this share of the world's (the
#: world's frame is the one a person starts from; a frame that merely ties with it, as the hand's does while the
#: hand keeps its orientation, is not a reason to change)
CLEARLY = 0.9


def features(u: np.ndarray) -> np.ndarray:
    """[1, u, |u|]: a motion linear in the input, and one that only its size sets (a dead-man's handle)."""
    return np.concatenate([np.ones((len(u), 1)), u, np.linalg.norm(u, axis=1, keepdims=True)], axis=1)


def to_frames(v: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """A world motion (6: velocity, turning rate) in each frame (F×3×3, world from frame): F×6."""
    return np.concatenate([frames.transpose(0, 2, 1) @ v[:3], frames.transpose(0, 2, 1) @ v[3:]], axis=1)


def identity() -> np.ndarray:
    return np.repeat(np.eye(3)[None], len(FRAMES), axis=0)


class Experience:
    """Observations under one mode: postures (N×d), inputs (N×k), motions in every frame (N×F×6), tasks (N codes),
    and each input's index among the distinct inputs held (a person holds a few stick positions again and again,
    so a prediction weighs the distinct inputs, not every observation)."""

    def __init__(self, limit: int, x: np.ndarray | None = None, u: np.ndarray | None = None,
                 v: np.ndarray | None = None, tasks: list | None = None, errors: np.ndarray | None = None):
        self.limit = limit
        self._new: list[tuple[np.ndarray, np.ndarray, np.ndarray, str | None]] = []
        self.inputs: dict[tuple[float, ...], int] = {}
        self.tasks: dict[str | None, int] = {}
        self._distinct = np.zeros((0, 0))  # the inputs' table as an array, rebuilt when an input is new
        self._x: np.ndarray | None
        self._u: np.ndarray | None
        self._v: np.ndarray | None
        self._x, self._u, self._v = (np.asarray(a, dtype=float) for a in (x, u, v)) if x is not None else (None,) * 3
        self._codes = None if u is None or self._u is None else np.array([self._code(row) for row in self._u],
                                                                         dtype=int)
        self._task = None if tasks is None else np.array([self.tasks.setdefault(t, len(self.tasks)) for t in tasks],
                                                         dtype=int)
        self._fit: tuple[np.ndarray, np.ndarray] | None = None
        #: per frame, over its held-out predictions: the summed error, the summed square of its difference from the
        #: world frame's on the same observation, and how many
        self.errors = np.zeros((3, len(FRAMES))) if errors is None else np.array(errors, dtype=float)

    def _code(self, u: np.ndarray) -> int:
        return self.inputs.setdefault(tuple(float(a) for a in u), len(self.inputs))

    def add(self, x: np.ndarray, u: np.ndarray, v: np.ndarray, task: str | None) -> None:
        self._new.append((x, u, v, task))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._new:
            xs, us, vs = (np.array(a) for a in list(zip(*self._new))[:3])
            codes = np.array([self._code(row) for row in us], dtype=int)
            tasks = np.array([self.tasks.setdefault(t, len(self.tasks)) for *_, t in self._new], dtype=int)
            if self._x is not None:
                xs, us, vs = (np.concatenate([a, b]) for a, b in ((self._x, xs), (self._u, us), (self._v, vs)))
                codes, tasks = np.concatenate([self._codes, codes]), np.concatenate([self._task, tasks])
            keep = slice(max(0, len(xs) - self.limit), None)  # the oldest go first: what it does now matters most
            self._x, self._u, self._v, self._codes, self._task = xs[keep], us[keep], vs[keep], codes[keep], tasks[keep]
            self._new, self._fit = [], None
        # an experience is made with observations (ForwardModel.load) or given one (observe) before it is read
        assert self._x is not None and self._u is not None and self._v is not None
        return self._x, self._u, self._v

    def task_codes(self) -> np.ndarray:
        self.arrays()
        assert self._task is not None  # kept with the observations
        return self._task

    def task_names(self) -> list[str | None]:
        """Each observation's task."""
        names: list[str | None] = [None] * len(self.tasks)
        for name, i in self.tasks.items():
            names[i] = name
        return [names[c] for c in self.task_codes()]

    def codes(self) -> tuple[np.ndarray, np.ndarray]:
        """(each observation's distinct-input index, the distinct inputs J×k)."""
        self.arrays()
        if len(self._distinct) != len(self.inputs):  # a new input was held: only then is the table rebuilt
            self._distinct = np.array(list(self.inputs))
        assert self._codes is not None  # kept with the observations
        return self._codes, self._distinct

    def design(self, u: np.ndarray, task: np.ndarray) -> np.ndarray:
        """The fit's features: the input's, shared by every task, and again for each task on its own."""
        f = features(u)
        p = f.shape[1]
        own = np.zeros((len(u), len(self.tasks) * p))
        rows = np.flatnonzero((task >= 0) & (task < len(self.tasks)))
        own[rows[:, None], task[rows, None] * p + np.arange(p)] = f[rows]
        return np.concatenate([f, own], axis=1)

    def fit(self, ridge: float) -> tuple[np.ndarray, np.ndarray]:
        """(coefficients of motion on the features, P×F×6; each observation's error under them, N×F×6)."""
        _, us, vs = self.arrays()
        if self._fit is None:
            assert self._task is not None  # kept with the observations
            f = self.design(us, self._task)
            flat = vs.reshape(len(vs), -1)
            shared = us.shape[1] + 2
            penalty = np.r_[np.ones(shared), np.full(f.shape[1] - shared, OWN_RIDGE)] * ridge * len(f)
            coef = np.linalg.solve(f.T @ f + np.diag(penalty), f.T @ flat)
            self._fit = (coef.reshape(-1, *vs.shape[1:]), (flat - f @ coef).reshape(vs.shape))
        return self._fit

    def frame(self) -> int:
        """The frame it predicts best in, by its held-out errors: the world's, unless another's were lower on the
        same observations by more than twice the standard error of the difference, and clearly lower."""
        total, paired, count = self.errors
        n = count[0]
        if n < JUDGED:
            return 0
        mean = total / n
        diff = (total - total[0]) / n  # mean of (error in this frame - error in the world's), per observation
        se = np.sqrt(np.maximum(paired / n - diff ** 2, 0.0) / n)
        better = (diff < -2 * se) & (mean < CLEARLY * mean[0])
        better[0] = False
        return int(np.argmin(np.where(better, mean, np.inf))) if better.any() else 0


class ForwardModel:
    """The person's model of its inputs, learned by practice and kept up to date during the task."""

    def __init__(self, posture_width: float = 0.3, input_width: float = 0.3, limit: int = 6000,
                 ridge: float = 1e-4):
        self.posture_width, self.input_width, self.limit, self.ridge = posture_width, input_width, limit, ridge
        self.memory: dict[str | None, Experience] = {}
        #: what a press of `mode` was seen to do: mode shown before -> after
        self.presses: dict[str | None, str | None] = {}

    def observe(self, key: Key, x: np.ndarray, u: np.ndarray, v: np.ndarray, frames: np.ndarray | None = None,
                judge: bool = False) -> None:
        """One observation: at posture ``x``, input ``u`` moved the tool by ``v`` (world frame); ``frames`` the
        rotations (F×3×3, world from frame) when the input began. ``judge``: first predict it in every frame, to
        learn which frame predicts best (a hold's first observation: its neighbours were seen before it)."""
        mode, task = key
        frames = identity() if frames is None else np.asarray(frames, dtype=float)
        v = np.asarray(v, dtype=float)
        e = self.memory.setdefault(mode, Experience(self.limit))
        if judge and (e._x is not None or e._new):
            guess, support = self._predict(e, task, np.asarray(x, float), np.atleast_2d(np.asarray(u, float)),
                                           frames, range(len(FRAMES)))
            if support[0] > 0:
                d = guess[:, 0] - v
                error = np.sum(d[:, :3] ** 2, axis=1) + TURN_M ** 2 * np.sum(d[:, 3:] ** 2, axis=1)
                e.errors += [error, (error - error[0]) ** 2, np.ones(len(FRAMES))]
        e.add(np.asarray(x, float), np.asarray(u, float), to_frames(v, frames), task)

    def frame(self, mode: str | None) -> str:
        """The frame the person predicts this mode's inputs in."""
        return FRAMES[self.memory[mode].frame()] if mode in self.memory else FRAMES[0]

    def predict(self, key: Key, x: np.ndarray, inputs: np.ndarray,
                frames: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(C×6 predicted motion in the world frame, C support) for C inputs at posture ``x`` on the key's task,
        in the frame it predicts best (``frames``: their rotations now; None: all the world's). The support is
        the weight of the near observations plus up to one for the whole fit (0, and no prediction: nothing seen
        in this mode)."""
        mode, task = key
        inputs = np.atleast_2d(np.asarray(inputs, dtype=float))
        if mode not in self.memory:
            return np.zeros((len(inputs), 6)), np.zeros(len(inputs))
        e = self.memory[mode]
        frames = identity() if frames is None else np.asarray(frames, dtype=float)
        motion, support = self._predict(e, task, np.asarray(x, float), inputs, frames, [e.frame()])
        return motion[0], support

    def _predict(self, e: Experience, task: str | None, x: np.ndarray, inputs: np.ndarray, frames: np.ndarray,
                 which) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
        """(W×C×6 world motion in each frame of ``which``, C support)."""
        which = list(which)
        xs, _, _ = e.arrays()
        coef, residual = e.fit(self.ridge)
        codes, distinct = e.codes()
        t = e.tasks.get(task, -1)
        same = np.where(e.task_codes() == t, 1.0, OTHER_TASK)
        d2 = np.sum((xs - x) ** 2, axis=1)
        near = np.exp(-0.5 * np.sum((inputs[:, None, :] - distinct[None, :, :]) ** 2, axis=2) / self.input_width ** 2)
        res = residual[:, which].reshape(len(xs), -1)  # N × (W·6)
        local, support = np.zeros((len(inputs), res.shape[1])), np.zeros(len(inputs))
        todo = np.ones(len(inputs), dtype=bool)
        flat = (codes[:, None] * res.shape[1] + np.arange(res.shape[1])).ravel()
        for scale in WIDER:  # the nearest postures that hold enough observations (as a person generalises)
            wx = np.exp(-0.5 * d2 / (scale * self.posture_width) ** 2) * same
            # each distinct input's posture-weighted sums: a Gaussian over inputs then weighs these
            weight = np.bincount(codes, wx, minlength=len(distinct))
            # every column's sums in one count (bin = input × column): each bin adds its rows in the same order
            moved = np.bincount(flat, (wx[:, None] * res).ravel(),
                                minlength=len(distinct) * res.shape[1]).reshape(len(distinct), res.shape[1])
            w = near[todo]
            s = w @ weight
            take = s >= ENOUGH if scale != WIDER[-1] else np.ones(len(s), dtype=bool)
            rows = np.flatnonzero(todo)[take]
            local[rows] = (w[take] @ moved) / (s[take] + SHRINK)[:, None]
            support[rows] = s[take]
            todo[rows] = False
            if not todo.any():
                break
        fitted = np.einsum("cp,pwj->cwj", e.design(inputs, np.full(len(inputs), t)), coef[:, which])
        motion = fitted + local.reshape(len(inputs), len(which), 6)  # C × W × 6, each in its own frame
        rot = frames[which]  # W × 3 × 3
        world = np.concatenate([np.einsum("wab,cwb->wca", rot, motion[..., :3]),
                                np.einsum("wab,cwb->wca", rot, motion[..., 3:])], axis=2)
        return world, support + len(xs) / (len(xs) + SHRINK)

    # what the study keeps between a person's practice and its episodes
    def state(self) -> dict:
        return {"memory": {k: (*e.arrays(), e.task_names(), e.errors.copy()) for k, e in self.memory.items()},
                "presses": dict(self.presses)}

    def load(self, state: dict) -> None:
        self.memory = {key: Experience(self.limit, xs, us, vs, tasks, errors)
                       for key, (xs, us, vs, tasks, errors) in state["memory"].items()}
        self.presses = dict(state["presses"])
