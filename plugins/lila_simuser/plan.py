"""The simulated person's own plan for a task, from the task's sheet and what it sees (never the expert's).

A place: bring the hand above the part to hold, lined up across it, down to it, close, lift, carry the object
over the target's opening, lower it to just above the floor (a tray: the clearest spot on it), open, take the
hand away, and watch the object come to rest. A pour: the same to the carry; then bring the cup's lip over the
target's opening and tip the cup away from its handle, hold it while the marbles run out, watching where they
land (aim again if they miss, tip further if they stay in), and set it upright.

A reach: the tool to the mark.

A grasp that did not take (the object does not follow the hand as it lifts) or an object that fell is seen, as a
person sees it: open, back off, and come again, up to ``tries`` grasps.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lila_core.errors import LilaError
from lila_core.view import Look, TaskSheet

from .geometry import angle_between, from_rotvec, matrix

DOWN = np.array([0.0, 0.0, -1.0])
PLACE = ("above", "down", "close", "lift", "carry", "lower", "open", "away", "watch", "done")
POUR = ("above", "down", "close", "lift", "carry", "tilt", "pour", "untilt", "done")
REACH = ("reach", "done")
MOVES = {"above", "down", "lift", "carry", "lower", "away", "tilt", "untilt"}
#: rad: how far the person first tips a cup to pour it (on its side), and at most (tipping further 0.25 at a
#: time while what it holds stays in)
TIP, MOST_TIP = math.pi / 2, 2.8


@dataclass
class Goal:
    """Bring ``point`` ('tool', 'object' or 'lip': the cup's lip) to ``position`` (within ``tolerance`` m) and,
    when ``orientation`` is given, turn the tool to it (errors below ``slack`` rad look right)."""

    point: str
    position: np.ndarray
    orientation: np.ndarray | None = None
    tolerance: float = 0.02
    slack: float = 0.5
    turning: bool = False  # a turn the task is about (a pour's tip): never taken as done half-way
    exact: bool = False  # never taken as reached when only near (the hand round the part before closing)
    #: how much an error along world x, y, z counts (a lift is about height: where it drifts sideways matters less)
    weights: tuple[float, float, float] = (1.0, 1.0, 1.0)
    #: heights above ``position`` that all count as there (a hand anywhere over the part is "above" it)
    rise: tuple[float, float] = (0.0, 0.0)

    def off(self, p: np.ndarray) -> np.ndarray:
        """The weighted distance of point(s) ``p`` (…×3) from the goal's position (or the span above it)."""
        d = np.asarray(p) - self.position
        if self.rise != (0.0, 0.0):
            d[..., 2] -= np.clip(d[..., 2], *self.rise)
        return np.linalg.norm(d * self.weights, axis=-1)


rotation = matrix
FLIP = np.diag([-1.0, -1.0, 1.0])


def turn_error(r: np.ndarray, want: np.ndarray) -> np.ndarray:
    """The angle (rad) between orientations ``r`` (3×3 or …×3×3) and ``want``; a two-finger grip turned half a
    turn about the tool's axis is the same grip."""
    return np.minimum(angle_between(want, r), angle_between(want @ FLIP, r))


class TaskPlan:
    def __init__(self, sheet: TaskSheet, config):  # type: ignore[no-untyped-def]
        self.sheet, self.config = sheet, config
        self.phases = {"pour": POUR, "place": PLACE, "reach": REACH}[sheet.kind]
        self.phase = self.phases[0]
        self.tries = 0
        self.gave_up = False
        self.grip: np.ndarray | None = None  # the tool's orientation lined up for the grasp
        #: (object minus tool once the fingers have closed, tool, time) of the last grasp
        self.closed_at: tuple[np.ndarray | None, np.ndarray, float] | None = None
        self.carried: np.ndarray | None = None  # the tool's orientation when lifted (a cup held upright)
        self.spot: np.ndarray | None = None  # where on the target it goes, from the target's position
        self.aim = np.zeros(2)  # a pour's correction, from where the marbles landed
        self.tip = TIP
        self.counted: set[str] = set()  # a container's contents it has seen
        self.poured: set[str] = set()  # those it saw out of the container, last it saw them
        self.since = 0.0  # when the current phase began
        self.still_since: float | None = None
        self.last_seen: dict[str, np.ndarray] = {}
        self.retreat: Goal | None = None

    # -- what it sees ------------------------------------------------------------------------------------------
    def _object(self, look: Look) -> tuple[np.ndarray, np.ndarray]:
        seen = look.objects[self.sheet.object]
        return np.asarray(seen.position), rotation(seen.orientation)

    def _target(self, look: Look) -> tuple[np.ndarray, np.ndarray]:
        seen = look.objects[self.sheet.target]
        return np.asarray(seen.position), rotation(seen.orientation)

    def part(self, look: Look) -> tuple[np.ndarray, np.ndarray]:
        """The part to hold, in the world, and the horizontal direction across it."""
        hold = self.sheet.hold
        if hold is None:
            raise LilaError(f"sim-user: the task sheet of {self.sheet.task!r} names no part to hold (TaskSheet.hold)")
        p, r = self._object(look)
        across = r @ np.asarray(hold.across)
        across[2] = 0.0
        return p + r @ np.asarray(hold.offset), across / max(1e-9, float(np.linalg.norm(across)))

    def lip(self, look: Look) -> np.ndarray:
        p, r = self._object(look)
        return p + r @ np.asarray(self.sheet.mouth)

    def point(self, look: Look, name: str) -> np.ndarray:
        tool = np.asarray(look.tool[:3])
        if name == "object":
            return self._object(look)[0]
        if name == "lip":
            return self.lip(look)
        return tool

    def follows(self, look: Look) -> bool:
        """Whether the object moves with the hand (it is held), as seen: it keeps its place in the hand."""
        if self.closed_at is None:
            return False
        # where the object sits in the hand, in the hand's own frame: one held turns with the hand
        rel = rotation(look.tool[3:7]).T @ (self._object(look)[0] - np.asarray(look.tool[:3]))
        if self.closed_at[0] is None:  # the first look with the fingers closed: how it sits in the hand
            self.closed_at = (rel, *self.closed_at[1:])
        return bool(np.linalg.norm(rel - self.closed_at[0]) < 0.03)

    def _in_target(self, look: Look, p: np.ndarray) -> np.ndarray:
        """A seen point in the target's own frame, from the centre of its opening's floor: a turned basket's walls
        are where it is turned to."""
        c, r = self._target(look)
        return r.T @ (np.asarray(p) - c) - np.asarray(self.sheet.opening.floor)

    def _within(self, d: np.ndarray) -> bool:
        """Whether a point (in the target's frame, from its floor's centre) is inside the opening's walls."""
        inside = self.sheet.opening.inside
        return bool(np.linalg.norm(d[:2]) < inside[0] if len(inside) == 1 else np.all(np.abs(d[:2]) < inside))

    def inside(self, look: Look, p: np.ndarray) -> bool:
        """Whether a point is within the target's opening (inside its walls, from just under its floor to a little
        over its rim), as seen, in the target's frame."""
        o = self.sheet.opening
        d = self._in_target(look, p)
        return self._within(d) and -0.01 < d[2] < o.rim[2] - o.floor[2] + 0.03

    def placed(self, look: Look) -> bool:
        """Whether the object lies in (or on) the target, as seen from the shapes the sheet gives, in the target's
        frame: in a container (upright), its centre inside the walls and all of its height below the rim; on a
        surface, upright, its centre where it fits and its bottom on the top."""
        o = self.sheet.opening
        p, r = self._object(look)
        d = self._in_target(look, p)
        up = self._target(look)[1][:, 2]
        depth = o.rim[2] - o.floor[2]
        if depth > 0:  # a container: it lies inside it, not on its walls, nor under it upturned
            return bool(self._within(d) and up[2] > 0.9 and -0.01 < d[2] < depth - self.sheet.height)
        return bool(self._within(d) and float(r[:, 2] @ up) > 0.9 and abs(d[2] - self.sheet.bottom) < 0.01)

    # -- the plan ----------------------------------------------------------------------------------------------
    def _go(self, phase: str, now: float) -> None:
        self.phase, self.since, self.still_since = phase, now, None

    def advance(self, now: float) -> None:
        self._go(self.phases[min(self.phases.index(self.phase) + 1, len(self.phases) - 1)], now)

    def back(self, look: Look, now: float) -> bool:
        """Go back one move to come again another way (False: nothing to go back to)."""
        i = self.phases.index(self.phase)
        if i == 0 and self.phase in MOVES:  # the first move: lift the hand from where it is seen, come again
            self.retreat = Goal("tool", np.asarray(look.tool[:3]) + [0, 0, 0.08], None, 0.03)
            return True
        if i == 0 or self.phases[i - 1] not in MOVES:
            return False
        self._go(self.phases[i - 1], now)
        return True

    def grip_orientation(self, look: Look) -> np.ndarray:
        """Pointing down, the fingers closing across the part; of the two ways round, the nearer."""
        _, across = self.part(look)
        tool_r = rotation(look.tool[3:7])
        if float(np.dot(tool_r[:, 1], across)) < 0:
            across = -across
        x = np.cross(across, DOWN)
        return np.column_stack([x, across, DOWN])

    def _spot(self, look: Look) -> np.ndarray:
        """The centre of the target's opening (on a tray, of the part of it the sheet shows the object fits on);
        on a tray where something already stands, the spot of that part furthest from it."""
        c, r = self._target(look)
        o = self.sheet.opening
        floor = c + r @ np.asarray(o.floor)
        if len(o.inside) == 1:
            return floor
        others = [np.asarray(s.position)[:2] for n, s in look.objects.items()
                  if n not in (self.sheet.object, self.sheet.target) and self.inside(look, np.asarray(s.position))]
        if not others:
            return floor
        hx, hy = o.inside
        grid = [floor + r @ [x, y, 0.0] for x in np.linspace(-hx, hx, 7) for y in np.linspace(-hy, hy, 7)]
        return max(grid, key=lambda p: min(float(np.linalg.norm(p[:2] - q)) for q in others))

    def goal(self, look: Look, now: float) -> Goal | str | None:
        """The goal now, 'gripper' (press it), or None (nothing to do: done, given up, or watching)."""
        if self.gave_up or self.phase == "done":
            return None
        if self.retreat is not None:
            return self.retreat
        ph, c = self.phase, self.config
        if ph == "reach":
            mark = np.asarray(look.objects[self.sheet.target].position)
            return Goal("tool", mark, None, self.sheet.opening.inside[0] * 0.8)
        part, _ = self.part(look)
        if ph == "above":  # anywhere from 4 to 15 cm over the part, lined up: whichever way the arm came
            self.grip = self.grip_orientation(look)
            return Goal("tool", part, self.grip, 0.02, c.align_tolerance, rise=(0.04, 0.15))
        if ph == "down":
            self.grip = self.grip_orientation(look)
            return Goal("tool", part, self.grip, 0.012, c.align_tolerance, exact=True)
        if ph == "close":
            if look.gripper_closed:
                self.advance(now)
                return None
            tool = np.asarray(look.tool[:3])
            self.tries += 1
            self.closed_at = (None, tool, now)
            self.advance(now)
            return "gripper"
        if ph == "open":
            self.advance(now)
            return "gripper" if look.gripper_closed else None
        if ph == "lift":
            assert self.closed_at is not None
            return Goal("tool", self.closed_at[1] + [0, 0, 0.15], None, 0.03, weights=(0.3, 0.3, 1.0))
        o = self.sheet.opening
        c_t, r_t = self._target(look)
        rim = c_t + r_t @ np.asarray(o.rim)
        if self.sheet.kind == "place" and ph in ("carry", "lower"):
            if self.spot is None:  # chosen once, kept on the target as it moves (a bumped basket)
                self.spot = self._spot(look) - c_t
            spot = c_t + self.spot
            if ph == "carry":
                return Goal("object", np.array([*spot[:2], rim[2] + self.sheet.bottom + 0.05]), None, 0.03)
            return Goal("object", spot + [0, 0, self.sheet.bottom + 0.025], None, 0.02)
        if ph == "away":
            return Goal("tool", np.asarray(look.tool[:3]) * [1, 1, 0] + [0, 0, rim[2] + 0.15], None, 0.04)
        over = np.array([*(rim[:2] + self.aim), rim[2]])
        if ph == "carry":  # a pour: the lip over the opening, the cup upright as it was lifted
            return Goal("lip", over + [0, 0, 0.07], self.carried, 0.025, c.turn_tolerance)
        if ph == "tilt":
            return Goal("lip", over + [0, 0, 0.035], self._tipped(look), 0.03, c.turn_tolerance, turning=True)
        if ph == "untilt":
            return Goal("tool", np.asarray(look.tool[:3]) + [0, 0, 0.0], self.carried, 0.05, c.turn_tolerance,
                        turning=True)
        return None  # pour, watch: holding still and watching

    def _tipped(self, look: Look) -> np.ndarray:
        """The cup as it was carried, tipped by ``tip`` about the horizontal axis that brings its top away from
        the handle (toward the lip)."""
        p, r = self._object(look)
        away = r @ np.asarray(self.sheet.mouth)
        away[2] = 0.0
        away /= max(1e-9, float(np.linalg.norm(away)))
        axis = np.cross([0.0, 0.0, 1.0], away)
        return from_rotvec(axis * self.tip) @ self.carried

    # -- watching ----------------------------------------------------------------------------------------------
    def reached(self, look: Look, now: float) -> None:
        """The current move's goal is reached: on to the next phase."""
        if self.retreat is not None:
            self.retreat = None
            return
        if self.phase == "lift":
            self.carried = rotation(look.tool[3:7])
        self.advance(now)

    def moving(self, look: Look, names: list[str], now: float, still_s: float = 1.0) -> bool:
        """Whether any of the named objects moved more than 5 mm lately (after ``still_s`` of stillness: no)."""
        moved = any(np.linalg.norm(np.asarray(look.objects[n].position) - self.last_seen.get(n, np.full(3, 9.0)))
                    > 0.005 for n in names)
        if moved:
            self.last_seen.update({n: np.asarray(look.objects[n].position) for n in names})
            self.still_since = now
        if self.still_since is None:
            self.still_since = now
        return now - self.still_since < still_s

    def watch(self, look: Look, now: float) -> str | None:
        """Judge what it sees: 'recover' (the grasp did not take, or the object fell), or None."""
        ph = self.phase
        in_hand = ph in ("lift", "carry", "lower", "tilt", "pour", "untilt")
        if in_hand and not (ph == "lift" and self._judging(look, now)) and not self.follows(look):
            return "recover"
        contents = [n for n in look.objects if self.sheet.contents and n.startswith(self.sheet.contents)]
        self.counted.update(contents)  # the contents it has seen, in the cup or out of it
        if contents:
            cup = self._object(look)[0]
            away = {n for n in contents if np.linalg.norm(np.asarray(look.objects[n].position) - cup) >= 0.06}
            self.poured = (self.poured | away) - (set(contents) - away)  # seen out of the cup, last it saw them
        if ph == "pour":
            if now - self.since > 1.0 and not self.moving(look, contents, now):
                out = [np.asarray(look.objects[n].position) for n in contents if n in self.poured]
                missed = [p for p in out if not self.inside(look, p)]
                if missed and len(missed) * 2 >= len(out):  # they land beside it: aim the other way
                    c_t, _ = self._target(look)
                    self.aim -= np.clip(np.mean(missed, axis=0)[:2] - c_t[:2], -0.03, 0.03)
                # what it has not seen come out it takes to be still in the cup (of those it counted; none
                # counted: as long as none has come out)
                stay = (len(self.counted) - len(self.poured)) * 2 >= len(self.counted) if self.counted \
                    else not self.poured
                if stay and self.tip < MOST_TIP:
                    self.tip += 0.25  # still mostly in the cup: tip it further
                    self._go("tilt", now)
                else:
                    self.advance(now)
        if ph == "watch" and not self.moving(look, [self.sheet.object], now):
            if self.placed(look):
                self._go("done", now)
            else:
                return "recover"
        return None

    def _judging(self, look: Look, now: float) -> bool:
        """A grasp is judged once the lift is under way (3 cm) or after a second and a settle."""
        assert self.closed_at is not None
        lifted = look.tool[2] > self.closed_at[1][2] + 0.03
        return not lifted and now - self.closed_at[2] < self.config.settle_s + 1.0

    def recover(self, look: Look, now: float) -> bool:
        """Open, back off 6 cm and start again from the approach (False: its tries are spent)."""
        if self.tries >= self.config.tries:
            self.gave_up = True
            return False
        p = np.asarray(look.tool[:3])
        self.retreat = Goal("tool", p + [0, 0, 0.06], None, 0.03)
        self.closed_at, self.spot, self.aim = None, None, np.zeros(2)
        self._go("above", now)
        return True

    def finished(self) -> bool:
        return self.phase == "done" or self.gave_up
