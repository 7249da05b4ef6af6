"""The simulated person: one model of a person at the input device, the same for every control method.

What it sees is a ``lila_core.PersonView`` and nothing else: the arm and the tool, the objects, the gripper and
the console, as a person at the robot sees them, ``delay_s`` late and with perceptual noise (``see_noise_m``,
``see_noise_rad``); and the task's sheet. Its plan is its own (plan.py).

What it knows of its inputs it has learned by trying them (forward.py): before the session it practises the
method on the same scene (``practice_s``), and it goes on learning during the task. Every input is judged by that
learned model alone: a stick deflection by the tool motion it predicts over ``horizon_s``, a ``mode`` press by
what the inputs would do in the mode it has seen that press bring, at the cost of a reaction time (``choice_s``).
While practising it also tries other inputs now and then (``explore``); in the task it tries something new when
nothing it knows helps.

Timing and noise follow the motor-control literature (see docs/studies.md): intermittent control corrects every
0.2–0.5 s (Gawthrop et al. 2011, Biol. Cybern. 104:31–51; the practised preset draws 0.2–0.35 s), visual
feedback arrives ~0.15 s late, hand noise grows with the command (Harris & Wolpert 1998, Nature 394:780–784),
a choice reaction costs ~0.4 s (Hick 1952).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import replace

import numpy as np
from threadpoolctl import threadpool_limits

import lila_core
from lila_core import InputDevice, InputFrame, LilaError
from lila_core.view import Look, PersonView, Seen

from .config import SimUserConfig
from .forward import ForwardModel
from .geometry import compose, from_rotvec, inverse, perturb, rotvec
from .plan import Goal, TaskPlan, rotation, turn_error
from .stick import candidates

#: the motion an input is credited with starts and ends this much after the input (the arm's response lags the
#: stick by a control period or two; a person sees the motion follow the hand)
LAG_S = 0.1
#: the motion seen over this long, from each moment of a hold, is one observation
WINDOW_S = 0.15
#: an object this near the closed hand, when last seen, is taken to be in it while it cannot be seen
HELD_M = 0.12


class SimPerson(InputDevice):
    plays_person = True
    privileged = False
    needs_session = True  # it opens onto the session's view
    watches = True  # and looks at it before every read

    def __init__(self, config: SimUserConfig):
        # its model's matrices are small: OpenBLAS's threads never help them, and beside other busy processes
        # (a study's workers, two cores) they spin against each other, a fit taking 211 ms instead of 2-4 ms.
        # The limit is the whole process's, from here on: a process that runs a simulated person runs sessions
        threadpool_limits(1, user_api="blas")
        self.config = config
        self.types_instructions = bool(config.request)  # the session need not ask anyone for one
        self.practice_s = config.practice_s
        self.practising = False
        self.rng = np.random.default_rng(config.seed)
        self.model = ForwardModel()
        self.view: PersonView | None = None
        self.switching_s = 0.0  # this session's time spent on mode presses (the stick released, choosing)
        self.tried: set[str | None] = set()  # the modes in which it has tried pressing `mode`

    def attach(self, view: PersonView) -> None:
        self.view = view

    @property
    def _view(self) -> PersonView:
        """The view handed to ``attach`` (``open`` has checked it, before any read)."""
        assert self.view is not None
        return self.view

    @property
    def _plan(self) -> TaskPlan:
        """The plan of the task under way (``_act`` makes it before it judges a goal by it)."""
        assert self.plan is not None
        return self.plan

    # -- practice, and what it leaves for a study that runs practice once per person and method ------------------
    def practise(self, make_world, grounding, seed, safety=None, tasks=None):  # type: ignore[no-untyped-def]
        from .practice import practise

        return practise(self, make_world, grounding, seed, safety, tasks)

    def experience(self) -> dict:
        return {**self.model.state(), "tried": sorted(self.tried, key=str)}

    def recall(self, experience: dict) -> None:
        self.model.load(experience)
        self.tried = set(experience.get("tried", ()))

    # -- the episode ---------------------------------------------------------------------------------------------
    def open(self) -> None:
        if self.view is None or (self.view.task is not None and self.view.sheet() is None):
            raise LilaError("sim-user: needs a scene that describes its tasks (Scene.sheet) to know what to do")
        look = self.view.look()
        if self.config.request and not look.console:
            self.view.submit_instruction(self.config.request)
        self.n_axes = int(self.config.axes or self.view.axes)
        self.candidates = np.array(candidates(self.n_axes, self.config.directions))
        self.looks: deque[Look] = deque()
        self.frames: dict[float, np.ndarray] = {}  # each look's frames (forward.FRAMES), as seen then
        #: each object as last seen, and where it sat in the closed hand then (None: not in it)
        self.remembered: dict[str, tuple[Seen, tuple[np.ndarray, tuple[float, ...]] | None]] = {}
        self.toward = np.array([1.0, 0.0])  # the last horizontal way from the hand to what it goes for
        #: each thing's error of judgement, and when it was judged (_misjudged)
        self.misjudged: dict[tuple[str, str], tuple[np.ndarray, float]] = {}
        self.plan: TaskPlan | None = None
        self.axes: tuple[float, ...] = (0.0,) * self.n_axes
        self.segment: tuple[float, np.ndarray] | None = None  # (since when, the input held)
        self.pending: list[tuple[float, float, np.ndarray]] = []  # held inputs whose effect is not yet seen
        self.busy_until = lila_core.now()
        self.queued: list[tuple[float, str]] = []
        self.next_decision = lila_core.now()
        self.stuck_s = 0.0
        self.progress: tuple[str, float, float] | None = None  # (phase, best cost seen, since when)
        self.backs = 0
        self.pressed_at = -math.inf
        self.press_from: tuple[str | None] | None = None
        self.switching_s = 0.0

    def _perceive(self, look: Look) -> Look:
        """The look with the person's perceptual noise (a position's depth along the line of sight from where it
        looks is judged ``see_depth_factor`` times worse than across it; each misjudgement drifts over
        ``see_drift_s`` rather than flickering from one look to the next), and what it cannot see now remembered
        where it last saw it (moved with the hand, if it was in the closed hand then). The contents of a container
        (marbles) are only counted while seen."""
        c = self.config
        names = list(look.objects)
        p = np.array([look.tool[:3], *(look.objects[n].position for n in names)], dtype=float)
        o = np.array([look.tool[3:7], *(look.objects[n].orientation for n in names)], dtype=float)
        keys = ["tool", *names]
        noise = self._misjudged([(k, "at") for k in keys], look.t) * c.see_noise_m
        if look.eye is not None:
            sight = p - np.asarray(look.eye, dtype=float)
            sight /= np.maximum(np.linalg.norm(sight, axis=1, keepdims=True), 1e-9)
            noise += sight * np.sum(sight * noise, axis=1, keepdims=True) * (c.see_depth_factor - 1.0)
        p = p + noise
        o = perturb(o, self._misjudged([(k, "turn") for k in keys], look.t) * c.see_noise_rad)
        objects = {n: Seen(tuple(p[i + 1].tolist()), tuple(o[i + 1].tolist())) for i, n in enumerate(names)}
        tool = tuple(p[0].tolist()) + tuple(o[0].tolist())
        self._remember(objects, tool, look.gripper_closed)
        q = np.asarray(look.q) + self._misjudged([("arm", "q")], look.t, len(look.q))[0] * c.see_noise_rad
        width = look.gripper + float(self._misjudged([("hand", "width")], look.t, 1)[0, 0]) * c.see_noise_m
        return replace(look, q=tuple(q.tolist()), tool=tool, objects=objects, gripper=width)

    def _misjudged(self, keys: list[tuple[str, str]], t: float, n: int = 3) -> np.ndarray:
        """Each thing's error of judgement now, in units of its noise: a first look draws it afresh; after that it
        drifts (a first-order process with time constant ``see_drift_s``), so a still hand looks still and a
        motion is seen better than a place, while the same std holds at any one look."""
        drift = self.config.see_drift_s
        out = self.rng.normal(0.0, 1.0, (len(keys), n))
        for i, key in enumerate(keys):
            if key in self.misjudged and drift > 0:
                old, since = self.misjudged[key]
                keep = math.exp(-max(0.0, t - since) / drift)
                out[i] = keep * old + math.sqrt(1.0 - keep * keep) * out[i]
            self.misjudged[key] = (out[i], t)
        return out

    def _remember(self, objects: dict[str, Seen], tool: tuple[float, ...], closed: bool) -> None:
        """Object permanence: each object seen is remembered (and, in the closed hand, where it sits in it); one
        not seen now is added back where it was last seen, carried by the hand if it was in it."""
        sheet = self._view.sheet()
        contents = sheet.contents if sheet is not None else None
        hand_p, hand_q = np.asarray(tool[:3]), tool[3:7]
        r = rotation(hand_q)
        for name, seen in objects.items():
            near = closed and float(np.linalg.norm(np.asarray(seen.position) - hand_p)) < HELD_M
            self.remembered[name] = (seen, (r.T @ (np.asarray(seen.position) - hand_p),
                                            compose(inverse(hand_q), seen.orientation)) if near else None)
        for name, (seen, in_hand) in self.remembered.items():
            if name in objects or (contents and name.startswith(contents)):
                continue
            if in_hand is not None and closed:  # carried along: where it is believed to be now
                seen = Seen(tuple((hand_p + r @ in_hand[0]).tolist()), compose(hand_q, in_hand[1]))
                self.remembered[name] = (seen, in_hand)
            objects[name] = seen

    def _frames(self, look: Look) -> np.ndarray:
        """The frames it can think of an input's motion in (forward.FRAMES; world from frame): the world's; the
        hand's; and the object's, level, facing from the hand to what it goes for (the object, or once it holds
        it the target), kept as it was when the hand is right over it."""
        sheet = self.plan.sheet if self.plan is not None else None
        if sheet is not None:
            name = sheet.target if look.gripper_closed or sheet.kind == "reach" else sheet.object
            if name in look.objects:
                d = np.asarray(look.objects[name].position[:2]) - np.asarray(look.tool[:2])
                if np.linalg.norm(d) >= 0.05:
                    self.toward = d / np.linalg.norm(d)
        x, y = self.toward
        toward = np.array([[x, -y, 0.0], [y, x, 0.0], [0.0, 0.0, 1.0]])
        return np.stack([np.eye(3), rotation(look.tool[3:7]), toward])

    def _task_of(self, look: Look) -> str | None:
        """The task an input's effect belongs to: as the console understood it, else the person's own."""
        return look.understood if look.understood is not None else self._view.task

    def _seen(self, now: float) -> Look:
        """What it sees now: the world as it was ``delay_s`` ago."""
        seen = self.looks[0]
        for look in self.looks:
            if look.t > now - self.config.delay_s + 1e-9:
                break
            seen = look
        return seen

    def _at(self, t: float) -> Look | None:
        for look in self.looks:
            if look.t >= t - 1e-9:
                return look
        return None

    # -- reading the device --------------------------------------------------------------------------------------
    def read(self) -> InputFrame | None:
        now = lila_core.now()
        look = self._perceive(self._view.look())
        self.looks.append(look)
        self.frames[look.t] = self._frames(look)
        self._learn(now)
        seen = self._seen(now)
        events = {e for t, e in self.queued if t <= now}
        self.queued = [(t, e) for t, e in self.queued if t > now]
        if now >= self.busy_until:
            if self.press_from is not None:  # what the press of `mode` was seen to do
                self.model.presses[self.press_from[0]] = seen.mode
                self.press_from = None
            self._act(seen, now)
        return InputFrame(axes=self.axes, events=frozenset(events))

    def _hold(self, intent: np.ndarray, now: float) -> None:
        """Hold an input until the next correction; the input held before is remembered for learning."""
        if self.segment is not None and np.any(self.segment[1]):
            self.pending.append((self.segment[0], now, self.segment[1]))
        self.segment = (now, intent)
        self.axes = self._noisy(intent) if np.any(intent) else (0.0,) * self.n_axes

    def _press(self, event: str, now: float) -> None:
        """Release the stick, and press after a reaction time."""
        self._hold(np.zeros(self.n_axes), now)
        self.queued.append((now + self.config.choice_s, event))
        wait = self.config.settle_s if event == "gripper" else self.config.delay_s + 0.1
        self.busy_until = now + self.config.choice_s + wait
        if event == "mode":
            self.switching_s += self.config.choice_s
            self.press_from = (self.looks[-1].mode,)
            self.pressed_at = now + self.config.choice_s

    def _learn(self, now: float) -> None:
        """Pair each input it held with the motion it saw while it was held, once that motion has been seen."""
        seen_until = now - self.config.delay_s
        keep = []
        for t0, t1, u in self.pending:
            if t1 + LAG_S > seen_until:
                keep.append((t0, t1, u))
                continue
            start, end = t0 + LAG_S, t1 + LAG_S
            begins = [start] + [look.t for look in self.looks if start < look.t <= end - WINDOW_S]
            for begin in begins:  # what it saw at each moment of the hold, over a short window
                a, b = self._at(begin), self._at(min(end, begin + WINDOW_S))
                if a is None or b is None or b.t - a.t < 0.09 or a.mode != b.mode or a.understood != b.understood:
                    continue
                dt = b.t - a.t
                v = (np.asarray(b.tool[:3]) - np.asarray(a.tool[:3])) / dt
                w = rotvec(rotation(b.tool[3:7]) @ rotation(a.tool[3:7]).T) / dt
                # a hold's first observation is also a test of each frame: its neighbours were all seen before it
                self.model.observe((a.mode, self._task_of(a)), np.asarray(a.q), u, np.concatenate([v, w]),
                                   self.frames.get(a.t), judge=begin == start)
        self.pending = keep
        remembered = now - self.config.delay_s - 3.0  # what it still remembers seeing
        while len(self.looks) > 2 and self.looks[1].t < remembered:
            self.frames.pop(self.looks.popleft().t, None)

    # -- acting --------------------------------------------------------------------------------------------------
    def _act(self, seen: Look, now: float) -> None:
        task = self._view.task
        if self.plan is None or self.plan.sheet.task != task:
            sheet = self._view.sheet()
            if sheet is None or sheet.object not in seen.objects or sheet.target not in seen.objects:
                return
            self.plan = TaskPlan(sheet, self.config)
        plan = self.plan
        if plan.finished():
            self._hold(np.zeros(self.n_axes), now)
            return
        if plan.watch(seen, now) == "recover":
            if plan.recover(seen, now) and seen.gripper_closed:
                self._press("gripper", now)
            else:
                self._hold(np.zeros(self.n_axes), now)
            return
        goal = plan.goal(seen, now)
        if goal == "gripper":
            self._press("gripper", now)
            return
        if goal is None:
            self._hold(np.zeros(self.n_axes), now)
            return
        assert isinstance(goal, Goal)
        off, turn = self._errors(seen, goal)
        if off <= goal.tolerance and turn <= 0.0:
            self.stuck_s = 0.0
            plan.reached(seen, now)
            self._hold(np.zeros(self.n_axes), now)
            if goal.turning:  # a tip takes time: hold it still a moment
                self.busy_until = now + self.config.settle_s
            return
        if now < self.next_decision:
            return
        lo, hi = self.config.interval_s
        self.next_decision = now + float(self.rng.uniform(lo, hi))
        if not self._progressing(plan.phase, off + self.config.turn_weight * turn, now):
            self._no_way(seen, goal, now, off)
            return
        self._decide(seen, goal, now, off, turn)

    def _errors(self, seen: Look, goal: Goal) -> tuple[float, float]:
        off = float(goal.off(self._plan.point(seen, goal.point)))
        if goal.orientation is None:
            return off, 0.0
        return off, max(0.0, float(turn_error(rotation(seen.tool[3:7]), goal.orientation)) - goal.slack)

    def _predicted_costs(self, seen: Look, goal: Goal, key, inputs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
        """Each input's cost after ``horizon_s`` by the learned model (inf where it knows nothing), and its
        support."""
        h = self.config.horizon_s
        motion, support = self.model.predict(key, np.asarray(seen.q), inputs, self.frames.get(seen.t))
        tool = np.asarray(seen.tool[:3])
        point = self._plan.point(seen, goal.point)
        arm = point - tool
        r0 = rotation(seen.tool[3:7])
        moved = point + (motion[:, :3] + np.cross(motion[:, 3:], arm)) * h
        costs = goal.off(moved)
        if goal.orientation is not None:
            turned = from_rotvec(motion[:, 3:] * h) @ r0
            costs = costs + self.config.turn_weight * np.maximum(0.0, turn_error(turned, goal.orientation)
                                                                 - goal.slack)
        return np.where(support > 0, costs, np.inf), support

    def _decide(self, seen: Look, goal: Goal, now: float, off: float, turn: float) -> None:
        c = self.config
        zero = np.zeros(self.n_axes)
        if off < c.dead_zone_m and turn <= 0:
            self._hold(zero, now)
            return
        base = off + c.turn_weight * turn
        task = self._task_of(seen)
        key = (seen.mode, task)
        costs, support = self._predicted_costs(seen, goal, key, self.candidates)
        gains = base - costs
        here = int(np.argmax(gains)) if np.isfinite(gains).any() else -1
        best = float(gains[here]) if here >= 0 else -np.inf
        # a press of `mode`: worth it when what a later mode (as seen before: one, two or three presses on) would
        # do beats this one, after the presses' reaction times
        after = self.model.presses.get(seen.mode, seen.mode)
        h = c.horizon_s
        cooled = now >= self.pressed_at + 2 * c.interval_s[1]
        mode_gain, ahead = -np.inf, after
        for presses in range(1, 4):
            if ahead == seen.mode or not cooled:
                break
            other, _ = self._predicted_costs(seen, goal, (ahead, task), self.candidates)
            if np.isfinite(other).any():
                mode_gain = max(mode_gain, float(np.max(base - other)) * h / (h + presses * c.choice_s))
            ahead = self.model.presses.get(ahead, seen.mode)
        least = 0.25 * c.dead_zone_m
        if self.practising and self.rng.random() < c.explore:  # practice: see what something else does
            if seen.mode not in self.tried or self.rng.random() < 0.1:
                self.tried.add(seen.mode)
                self._press("mode", now)
            else:
                self._hold(self.candidates[int(self.rng.integers(len(self.candidates)))], now)
            return
        if mode_gain > max(1.5 * best, least):
            self._press("mode", now)
            return
        if best >= least:
            self.stuck_s = 0.0
            self._hold(self.candidates[here], now)
            return
        self._stuck(seen, goal, now, off, support, after, cooled)

    def _stuck(self, seen: Look, goal: Goal, now: float, off: float, support: np.ndarray,  # type: ignore[no-untyped-def]
               after, cooled: bool) -> None:
        """Nothing it knows helps: nudge the stick a little some way, or try another mode; after a while, near enough
        counts as there (never a tip half done); far away, go back a move and come again another way."""
        c = self.config
        self.stuck_s += c.interval_s[0]
        if self.stuck_s >= c.patience_s:
            self._no_way(seen, goal, now, off)
            return
        if cooled and (after != seen.mode or seen.mode not in self.tried):
            self.tried.add(seen.mode)
            self._press("mode", now)
            return
        gentle = np.flatnonzero(np.linalg.norm(self.candidates, axis=1) <= 0.3)
        self._hold(self.candidates[int(self.rng.choice(gentle))], now)  # a small nudge, to see what it does

    def _no_way(self, seen: Look, goal: Goal, now: float, off: float) -> None:
        """No closer for a while: near enough counts as there (the hand round the part: only when quite near;
        a tip: never half done); far away, go back a move and come again another way."""
        c = self.config
        self.stuck_s, self.progress = 0.0, None
        near = c.near_factor if not goal.exact else min(1.5, c.near_factor)
        if off <= goal.tolerance * near and not goal.turning:
            self._plan.reached(seen, now)
        elif self.backs < c.tries and self._plan.back(seen, now):
            self.backs += 1
        self._hold(np.zeros(self.n_axes), now)

    def _progressing(self, phase: str, cost: float, now: float) -> bool:
        """Whether the current move has come closer lately: what it sees, whatever its model predicted."""
        if self.progress is None or self.progress[0] != phase or cost < self.progress[1] - self.config.dead_zone_m:
            self.progress = (phase, cost, now)
        return now - self.progress[2] < 2 * self.config.patience_s

    def _noisy(self, axes: np.ndarray) -> tuple[float, ...]:
        a = np.asarray(axes, dtype=float)
        std = self.config.noise * np.abs(a) + self.config.noise_floor * (a != 0)
        return tuple(float(x) for x in np.clip(a + self.rng.normal(0.0, 1.0, a.shape) * std, -1.0, 1.0))

    def stats(self) -> dict:
        return {"mode_switch_s": self.switching_s}
