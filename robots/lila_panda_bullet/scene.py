"""The breakfast buffet: the paper's five tasks on a table in front of the Panda, scored by their subtasks.

Tasks (named as in the real release): ``pick-banana`` (banana into the basket), ``pick-fruit-basket`` (the
basket, by its handle, onto the tray), ``pick-cereal`` (the bowl onto the tray), ``pour-cereal`` (the marbles
from the blue cup into the bowl standing on the tray), ``pour-coffee`` (the marbles into the coffee cup).
Subtasks: ``reach`` (the tool at the object's grasp region), ``grasp`` (lifted and held between the fingers),
``bring`` (the object at its target), ``complete``. A grasp needs both fingers touching the object when the
gripper closes; a fixed constraint then holds it until the gripper opens — never an object at a distance.
``bring`` and ``complete`` need the object grasped since the task was set up. ``complete`` is scored only once it
has held for a second: the object resting wholly inside the target's real volume, judged in the target's own frame
(every corner of its boxes within the walls and above the top of the floor, its centre below the rim; on the tray:
upright, all of it over the tray's top) with the gripper open, or at least half the marbles resting inside the cup
or bowl — never a banana still falling, never marbles in flight, never an object the gripper did not bring.
"""
from __future__ import annotations

import itertools
import math

import numpy as np

from lila_core import LilaError, RobotBackend, RobotState, Scene, Subgoal, require_physics
from lila_core.view import Opening, Part, Seen, TaskSheet

from . import objects as obj
from .config import BreakfastConfig
from .language import ANNOTATIONS, REQUESTS
from .robot import ANGLED_VIEW, TOP_VIEW

TASKS = ("pick-banana", "pick-fruit-basket", "pick-cereal", "pour-cereal", "pour-coffee")
#: tool orientation pointing down with the fingers closing along world y; R_X for closing along world x
R_Y = np.diag([1.0, -1.0, -1.0])
R_X = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
TRAY = np.array([0.58, -0.28])
TRAY_HALF = np.array([0.14, 0.18])
TRAY_TOP = 0.01  # the tray's top above its frame (its centre)
SIGNS = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))  # a box's corners, in units of its half-sizes
TOUCH = 0.002  # m: slack for shapes at rest on or against each other, which PyBullet lets overlap (<0.1 mm here)
TIP = 2.2  # rad: how far a pour tips the cup (about 125°)
REST_S = 1.0  # how long a placed object (or poured marbles) must rest inside to count
UPRIGHT = 0.9  # the least z-z entry of an upright object's rotation: its z axis within ~25° of vertical
CUP_REACH = 0.06  # m: a marble nearer the blue cup's origin than this is in the cup, however it is held
MARBLE_REST_SPEED = 0.1  # m/s: a marble slower than this, inside the cup, has landed (one in flight is faster)
GRIPPER_OPEN = 0.06  # finger opening (m) that counts as let go: wider than any object here (fully open: 0.08)


#: where a person holds each object, in the object's own frame (its first part's centre, objects.py), read off
#: the shapes: the middle of the banana's middle piece, a little above its centre; the green handle bar on the
#: basket's near end (x = -(0.08 + 0.012), z = 0.06 + 0.02 - 0.003); the bowl's near wall 8 mm under its top edge
#: (radius 0.065, top at 0.045 - 0.004); the upper half of the cup's handle (y = 0.03 + 0.012, its centre at
#: 0.07 - 0.03 - 0.0025, 1.2 cm up). ``across``: the part's thin side, which the fingers close across.
HOLD = {"banana": Part("middle", (0.0, 0.0, 0.005), (0.0, 1.0, 0.0)),
        "basket": Part("handle", (-0.092, 0.0, 0.077), (1.0, 0.0, 0.0)),
        "bowl": Part("rim", (-0.065, 0.0, 0.033), (1.0, 0.0, 0.0)),
        "cup": Part("handle", (0.0, 0.042, 0.0495), (0.0, 1.0, 0.0))}
#: the blue cup's lip it pours from, in its frame: the rim (radius 0.03, 0.0675 up) opposite the handle (+y)
LIP = (0.0, -0.03, 0.0675)
#: (height above, depth below) each object's frame
SHAPE = {"banana": (0.016, 0.016), "basket": (0.1, 0.003), "bowl": (0.041, 0.004), "cup": (0.0675, 0.0025)}
#: the containers' inner volumes as their walls show them, in their own frames (the floor's centre, objects.py):
#: the top of the floor, the rim (the walls' top), and the inside of the walls (half-widths x, y, or the radius of
#: the circle the walls touch). Scoring judges containment by them, and a person sees them.
OPENINGS = {"basket": Opening((0.0, 0.0, 0.003), (0.0, 0.0, 0.057), (0.08 - 0.003, 0.1 - 0.003)),
            "bowl": Opening((0.0, 0.0, 0.004), (0.0, 0.0, 0.041), (0.065 - 0.004,)),
            "coffee": Opening((0.0, 0.0, 0.0025), (0.0, 0.0, 0.0775), (0.045 - 0.0025,))}
#: how far the things set on the tray reach from their centres along x and y (their boxes' outer corners: the
#: basket's handles and long walls, the bowl's eight walls), and the coffee cup standing on it: its centre in the
#: tray's frame and its reach
REACH = {"basket": (0.098, 0.103), "bowl": (0.0707, 0.0707)}
COFFEE_ON_TRAY, COFFEE_REACH = (-0.09, -0.11), 0.0485


def on_tray(name: str) -> Opening:
    """Where on the tray the centre of ``name`` can stand for the whole of it to lie on the tray's top beside the
    coffee cup (a band beyond the cup, the full width the object leaves), in the tray's frame: what a person
    sees when setting it down there."""
    hx, hy = (float(h) for h in TRAY_HALF - REACH[name])
    low = COFFEE_ON_TRAY[1] + COFFEE_REACH + REACH[name][1]  # its near edge just beyond the cup's far edge
    centre = (0.0, (low + hy) / 2, TRAY_TOP)
    return Opening(centre, centre, (hx, (hy - low) / 2))


SHEET_WORDS = {
    "pick-banana": "Pick up the banana by its middle and put it in the basket: done when it lies in the basket.",
    "pick-fruit-basket": "Pick up the fruit basket by its green handle and set it on the black tray.",
    "pick-cereal": "Pick up the green bowl by its rim and set it on the black tray.",
    "pour-cereal": "Pick up the blue cup by its handle and pour its marbles into the green bowl.",
    "pour-coffee": "Pick up the blue cup by its handle and pour its marbles into the yellow coffee cup."}


def _in_reach(marble: np.ndarray, cup: np.ndarray) -> bool:
    """Whether a marble at ``marble`` is in the blue cup standing at ``cup`` (its body's origin)."""
    return bool(np.linalg.norm(marble - cup) < CUP_REACH)


def quat(r: np.ndarray) -> tuple[float, float, float, float]:
    from .kinematics import quat_from_matrix

    x, y, z, w = (float(v) for v in quat_from_matrix(r))
    return x, y, z, w


def rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


class BreakfastScene(Scene):
    tasks = TASKS
    subtasks = ("reach", "grasp", "bring", "complete")
    default_robot = "panda-bullet"
    #: tool position relative to the target for pouring, found by trying offsets in the simulator
    POUR_CEREAL = np.array([0.0, 0.02, 0.165])
    POUR_COFFEE = np.array([0.0, -0.02, 0.22])
    #: the lip's height over the target's base in a pour about the lip: where a pour about the hand leaves it
    LIP_HEIGHT = {"pour-cereal": 0.18, "pour-coffee": 0.235}

    def __init__(self, config: BreakfastConfig):
        self.config = config
        self.robot: RobotBackend | None = None
        self.bodies: dict[str, int] = {}
        self.marble_ids: list[int] = []
        self.gripped: tuple[int, int] | None = None  # (object body, constraint id)
        self.task: str | None = None
        self.grasped: dict[str, tuple[np.ndarray, float]] = {}  # object -> (grasp point, banana yaw) when grasped
        self.since: dict[str, float] = {}  # task -> session time since which its success has held
        self.taken: set[str] = set()  # objects grasped (held and lifted) since the task was set up
        self.brought: set[str] = set()  # and brought to their target since (complete needs both)
        self.corners: dict[str, np.ndarray] = {}  # object -> the corners of its boxes, in its frame

    # -- building -------------------------------------------------------------------------------------------
    def setup(self, robot: RobotBackend) -> None:
        physics = require_physics(robot, "pybullet", "the breakfast scene")
        if robot.dof != 7 or len(physics.fingers) != 2:
            raise LilaError("the breakfast scene needs a 7-joint arm with a two-finger gripper (panda-bullet)")
        self.robot = robot
        self.sim, self.arm, self.fingers, self.hand = physics.client, physics.robot_id, physics.fingers, physics.hand
        physics.after_step.append(self._gripper)
        # a person watches the page's views: the angled camera (its depth judged worst) and, when the page shows
        # it (camera_top), the one from above
        top = bool(getattr(getattr(robot, "config", None), "camera_top", True))
        self.eyes = [self._eye(*ANGLED_VIEW)] + ([self._eye(*TOP_VIEW[:3], -89.9)] if top else [])
        x, y, z = (float(v) for v in self.eyes[0])
        self.viewpoint = (x, y, z)

    def _eye(self, target, distance: float, yaw: float, pitch: float) -> np.ndarray:  # type: ignore[no-untyped-def]
        """Where a camera given as PyBullet's (target, distance, yaw, pitch) is."""
        m = np.array(self.sim.computeViewMatrixFromYawPitchRoll(target, distance, yaw, pitch, 0, 2)).reshape(4, 4).T
        return -m[:3, :3].T @ m[:3, 3]

    def _clear(self) -> None:
        self._release()
        # newest first: PyBullet hands removed ids back last-in first-out, so the next reset's bodies get the
        # same ids in the same order (ids in another order step the same world slightly differently)
        for body in reversed([*self.bodies.values(), *self.marble_ids]):
            self.sim.removeBody(body)
        self.bodies, self.marble_ids = {}, []

    def reset(self, seed: int | None = None) -> None:
        self._clear()
        self.grasped, self.since, self.taken, self.brought = {}, {}, set(), set()
        rng = np.random.default_rng(seed)
        j = lambda: rng.normal(0, self.config.randomize, 2)  # noqa: E731
        s = self.sim
        self.bodies["tray"] = obj.tray(s, [*TRAY, 0.0])
        self.bodies["basket"] = obj.basket(s, [*(np.array([0.42, 0.30]) + j()), 0.0])
        self.bodies["banana"] = obj.banana(s, [*(np.array([0.60, 0.10]) + j()), 0.0], float(rng.normal(0, 0.2)))
        self.bodies["bowl"] = obj.bowl(s, [*(np.array([0.36, -0.14]) + j()), 0.0])
        cup_xy = np.array([0.46, 0.02]) + j()
        self.bodies["cup"] = obj.cup(s, [*cup_xy, 0.0], 0.03, 0.07, obj.BLUE, handle=True)
        self.bodies["coffee"] = obj.cup(s, [0.49, -0.39, 0.02], 0.045, 0.08, obj.YELLOW, handle=False)
        self.task = None
        self._settle()

    def arrange(self, task: str) -> None:
        """Task-specific layout, after a reset or when a session switches tasks (the loop calls it with the
        arm at rest). After a reset, for pour-cereal the bowl stands on the tray. Mid-session nothing is moved
        (the bowl is poured into where it stands). A pour fills the blue cup with marbles when it holds fewer
        than half of them (the first pour, or one after another pour: the marbles poured before are cleared
        away, as a person refilling the cup would)."""
        fresh, self.task = self.task is None, task
        # a task's success is timed from its own set-up, and its grasp and bring made since
        self.since, self.taken, self.brought = {}, set(), set()
        if task == "pour-cereal" and fresh:
            self.sim.resetBasePositionAndOrientation(self.bodies["bowl"], [0.60, -0.21, 0.021], [0, 0, 0, 1])
        cup = self.position("cup")
        upright = self._upright("cup") and not self.holding("cup")
        if task.startswith("pour") and upright and self._in_cup() * 2 < max(1, len(self.marble_ids)):
            for m in reversed(self.marble_ids):  # newest first, as in _clear
                self.sim.removeBody(m)
            # marbles only where they are poured: ten rolling spheres are most of the scene's physics cost;
            # placed in the cup where it stands (its frame is its floor's centre)
            self.marble_ids = obj.marbles(self.sim, [*cup[:2], cup[2] - 0.0025], self.config.marbles)
        if task == "pour-cereal" or self.marble_ids:
            self._settle()
        self.start = {name: self.position(name) for name in self.bodies}

    def _near_cup(self, marble: int) -> bool:
        """Whether a marble is in the blue cup (within its body's reach, however it is held)."""
        return _in_reach(np.asarray(self.sim.getBasePositionAndOrientation(marble)[0]), self.position("cup"))

    def _in_cup(self) -> int:
        return sum(self._near_cup(m) for m in self.marble_ids)

    def _upright(self, name: str) -> bool:
        quat = self.sim.getBasePositionAndOrientation(self.bodies[name])[1]
        return float(self.sim.getMatrixFromQuaternion(quat)[8]) > UPRIGHT

    def _settle(self, steps: int = 120) -> None:
        for _ in range(steps):
            self.sim.stepSimulation()

    # -- geometry ---------------------------------------------------------------------------------------------
    def position(self, name: str) -> np.ndarray:
        return np.asarray(self.sim.getBasePositionAndOrientation(self.bodies[name])[0])

    def yaw(self, name: str) -> float:
        return float(self.sim.getEulerFromQuaternion(self.sim.getBasePositionAndOrientation(self.bodies[name])[1])[2])

    def grasp_point(self, name: str) -> np.ndarray:
        p = self.position(name)
        if name == "banana":
            return p + [0, 0, 0.016]
        if name == "basket":  # the handle on the end nearest the robot
            return p + [-0.092, 0, 0.08]
        if name == "bowl":
            return p + [-0.065, 0, 0.035]
        if name == "cup":
            return p + [0, 0.042, 0.06]
        raise KeyError(name)

    # -- grasping ----------------------------------------------------------------------------------------------
    def _touching(self, body: int) -> bool:
        s, left, right = self.sim, *self.fingers
        return bool(s.getContactPoints(self.arm, body, left) and s.getContactPoints(self.arm, body, right))

    def _gripper(self, closed: bool) -> None:
        """Called by the robot every step with the gripper command: attach what both fingers touch."""
        if not closed:
            self._release()
            return
        if self.gripped is not None:
            return
        for name in ("banana", "basket", "bowl", "cup"):
            body = self.bodies.get(name)
            if body is not None and self._touching(body):
                s, panda = self.sim, self.arm
                # a constraint's frames are relative to each body's centre of mass (the hand's lies 4 cm along
                # its axis from its link frame): the object held where it is, not 4 cm further into the hand
                hand = s.getLinkState(panda, self.hand, computeForwardKinematics=True)
                ob = s.getBasePositionAndOrientation(body)
                inv_p, inv_o = s.invertTransform(hand[0], hand[1])
                rel_p, rel_o = s.multiplyTransforms(inv_p, inv_o, ob[0], ob[1])
                cid = s.createConstraint(panda, self.hand, body, -1, s.JOINT_FIXED, [0, 0, 0], rel_p, [0, 0, 0], rel_o)
                s.changeConstraint(cid, maxForce=300)
                self.gripped = (body, cid)
                self.grasped[name] = (self.grasp_point(name), self.yaw(name))
                return

    def _release(self) -> None:
        if self.gripped is not None:
            try:
                self.sim.removeConstraint(self.gripped[1])
            except Exception:
                pass
            self.gripped = None

    def holding(self, name: str) -> bool:
        return self.gripped is not None and self.gripped[0] == self.bodies.get(name)

    # -- tasks --------------------------------------------------------------------------------------------------
    @staticmethod
    def _object(task: str) -> str:
        return {"pick-banana": "banana", "pick-fruit-basket": "basket", "pick-cereal": "bowl",
                "pour-cereal": "cup", "pour-coffee": "cup"}[task]

    def _target(self, task: str) -> np.ndarray:
        if task == "pick-banana":
            return self.position("basket")
        if task in ("pick-fruit-basket", "pick-cereal"):
            return np.array([0.60, -0.22, 0.02])  # clear of the coffee cup on the tray's near corner
        return self.position("bowl" if task == "pour-cereal" else "coffee")

    def _subgoals(self, task: str) -> list[Subgoal]:
        """The task's waypoints from where the objects are now; while the object is held, from where it was
        grasped (so the lift is relative to the grasp, and a bumped object is followed before it)."""
        name = self._object(task)
        g, yaw = self.grasped[name] if self.holding(name) and name in self.grasped else \
            (self.grasp_point(name), self.yaw("banana"))
        r_grasp = R_X if name in ("bowl", "basket") else (rot_z(yaw) @ R_Y if name == "banana" else R_Y)
        o = quat(r_grasp)
        above = lambda p, dz: (float(p[0]), float(p[1]), float(p[2] + dz))  # noqa: E731
        goals = [Subgoal("move", above(g, 0.12), o, 0.02), Subgoal("move", above(g, 0.0), o, 0.012),
                 Subgoal("grasp", above(g, 0.0), o), Subgoal("move", above(g, 0.15), o, 0.03)]
        t = self._target(task)
        if task.startswith("pour") and self.config.pour_pivot == "lip":
            goals += self._lip_pour(task, t, r_grasp)
        elif task.startswith("pour"):
            # where the tool holds the handle so that, tilted, the cup's mouth is over the target's opening
            pre = np.asarray(t) + (self.POUR_CEREAL if task == "pour-cereal" else self.POUR_COFFEE)
            poured = quat(rot_x(TIP) @ r_grasp)
            goals += [Subgoal("move", above(pre, 0.0), o, 0.025), Subgoal("move", above(pre, 0.0), poured, 0.03),
                      Subgoal("move", above(pre, 0.0), o, 0.03)]
        else:
            lift = {"pick-banana": 0.17, "pick-fruit-basket": 0.16, "pick-cereal": 0.09}[task]
            beside_handle = [0, 0, 0]
            offset = self.grasp_point(name) - self.position(name)  # constant: grasp points sit at fixed offsets
            drop = offset + t + beside_handle + [0, 0, 0.02 if task != "pick-banana" else 0.07]
            od = quat(R_Y) if task == "pick-banana" else o  # turn the banana to lie along the basket
            goals += [Subgoal("move", above(t + offset + beside_handle, lift), od, 0.03),
                      Subgoal("move", above(drop, 0.0), od, 0.02), Subgoal("release", above(drop, 0.0), od),
                      Subgoal("move", above(drop, 0.12), od, 0.03)]
        return goals

    def _lip_pour(self, task: str, target: np.ndarray, r_grasp: np.ndarray) -> list[Subgoal]:
        """A pour about the cup's lip: the lip brought over the target's centre (as high as a pour about the hand
        leaves it), then the cup tipped in quarters with the lip kept there, and turned back in two halves."""
        lip = r_grasp.T @ (np.asarray(LIP) - (self.grasp_point("cup") - self.position("cup")))  # in the tool frame
        held = np.asarray(target) + [0.0, 0.0, self.LIP_HEIGHT[task]]

        def at(angle: float, tolerance: float) -> Subgoal:
            r = rot_x(angle) @ r_grasp
            return Subgoal("move", tuple(float(x) for x in held - r @ lip), quat(r), tolerance)

        return [at(0.0, 0.025), *(at(TIP * k / 4, 0.03) for k in range(1, 5)), at(TIP / 2, 0.03), at(0.0, 0.03)]

    def subgoals(self, task: str) -> list[Subgoal]:
        return self._subgoals(task)

    # -- what a person sees ------------------------------------------------------------------------------------
    def visible(self) -> dict[str, Seen]:
        out = {}
        for name, body in [*self.bodies.items(), *((f"marble-{k}", m) for k, m in enumerate(self.marble_ids))]:
            out[name] = Seen(*self.sim.getBasePositionAndOrientation(body))  # two tuples of floats
        return out

    def hidden(self) -> set[str]:
        """What neither of a person's views shows: an object is seen from a view when the straight line from that
        camera to it meets nothing else first (a marble inside the opaque cup, the banana under the hand)."""
        names = [*self.bodies, *(f"marble-{k}" for k in range(len(self.marble_ids)))]
        ids = [*self.bodies.values(), *self.marble_ids]
        ends = [self.sim.getBasePositionAndOrientation(b)[0] for b in ids]
        seen = np.zeros(len(ids), dtype=bool)
        for eye in self.eyes:
            hits = self.sim.rayTestBatch([tuple(eye)] * len(ids), ends)
            seen |= [h[0] in (-1, body) for h, body in zip(hits, ids)]
        return {n for n, s in zip(names, seen) if not s}

    def sheet(self, task: str) -> TaskSheet:
        """The task as the paper's participants had it, in visible terms: the marks on each object where it is
        held are the parts a person would take (the banana's middle, the basket's handle bar, the bowl's rim
        nearest the arm, the cup's handle), the openings are the containers' walls and floors (objects.py), and on
        the tray the part of its top where the object fits whole beside the coffee cup."""
        name = self._object(task)
        target = {"pick-banana": "basket", "pick-fruit-basket": "tray", "pick-cereal": "tray",
                  "pour-cereal": "bowl", "pour-coffee": "coffee"}[task]
        opening = on_tray(name) if target == "tray" else OPENINGS[target]
        return TaskSheet(task=task, kind="pour" if task.startswith("pour") else "place", object=name,
                         hold=HOLD[name], target=target, opening=opening, words=SHEET_WORDS[task],
                         height=SHAPE[name][0], bottom=SHAPE[name][1],
                         mouth=LIP if name == "cup" else None,
                         contents="marble-" if task.startswith("pour") else None)

    def held(self, task: str) -> bool:
        return self.holding(self._object(task))

    # -- scoring ------------------------------------------------------------------------------------------------
    def _frame(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """``name``'s body frame in the world: its origin and rotation matrix."""
        p, o = self.sim.getBasePositionAndOrientation(self.bodies[name])
        return np.asarray(p), np.asarray(self.sim.getMatrixFromQuaternion(o)).reshape(3, 3)

    def _local(self, points: np.ndarray, name: str) -> np.ndarray:
        """World points (…×3) in ``name``'s own frame."""
        c, r = self._frame(name)
        return (np.asarray(points) - c) @ r

    def _outline(self, name: str) -> np.ndarray:
        """The corners of the boxes ``name`` is built of (every object set down here is boxes), in the world: the
        whole of it, as it collides. Its shapes are read from the physics once (they never change)."""
        if name not in self.corners:
            corners = []
            for shape in self.sim.getCollisionShapeData(self.bodies[name], -1):
                half, at = np.asarray(shape[3]) / 2, np.asarray(shape[5])
                turn = np.asarray(self.sim.getMatrixFromQuaternion(shape[6])).reshape(3, 3)
                corners += [at + turn @ (half * signs) for signs in SIGNS]
            self.corners[name] = np.array(corners)
        c, r = self._frame(name)
        return c + self.corners[name] @ r.T

    @staticmethod
    def _within(xy: np.ndarray, inside: tuple[float, ...], slack: float = 0.0) -> bool:
        """Whether every point (…×2) lies inside a radius, or inside half-widths, of the origin."""
        if len(inside) == 1:
            return bool(np.all(np.linalg.norm(xy, axis=-1) < inside[0] + slack))
        return bool(np.all(np.abs(xy) < np.asarray(inside) + slack))

    def _inside(self, p: np.ndarray, container: str,
                frame: tuple[np.ndarray, np.ndarray] | None = None) -> bool:
        """Whether point ``p`` (a marble's centre) is within ``container``'s real inner volume, in the container's
        own frame (``_frame``, read here unless given): inside its walls, between the top of its floor and its rim,
        the container upright (never a cylinder above it, nor the space under an upturned one)."""
        o = OPENINGS[container]
        c, r = self._frame(container) if frame is None else frame
        d = (np.asarray(p) - c) @ r
        return bool(r[2, 2] > UPRIGHT and self._within(d[:2], o.inside) and o.floor[2] < d[2] < o.rim[2])

    def _contained(self, name: str, container: str) -> bool:
        """Whether all of ``name`` lies inside ``container``, in the container's own frame: every corner inside its
        walls and none under the top of its floor, its centre below the rim, the container upright."""
        o = OPENINGS[container]
        d = self._local(self._outline(name), container)
        centre = self._local(self.position(name), container)
        return bool(self._upright(container) and self._within(d[:, :2], o.inside, TOUCH)
                    and d[:, 2].min() > o.floor[2] - TOUCH and centre[2] < o.rim[2])

    def _on_tray(self, name: str) -> bool:
        """Whether ``name`` stands upright on the tray, all of it over the tray's top and its lowest point on it (not
        half off, upside down, or on top of something else), in the tray's frame."""
        d = self._local(self._outline(name), "tray")
        return bool(self._upright(name) and self._within(d[:, :2], tuple(TRAY_HALF))
                    and abs(d[:, 2].min() - TRAY_TOP) < TOUCH)

    def _at_rest(self, body: int, speed: float = 0.02) -> bool:
        """Slower than ``speed`` (m/s); a placed object also barely turning. (A marble rolling slowly round a
        cup's floor spins fast, so only its speed is asked.)"""
        linear, angular = self.sim.getBaseVelocity(body)
        return bool(np.linalg.norm(linear) < speed and (body in self.marble_ids or np.linalg.norm(angular) < 0.5))

    def _rested(self, key: str, now_inside: bool, now: float) -> bool:
        """True once ``now_inside`` has held for ``REST_S`` of the robot's time (``state.t``) without a break."""
        if not now_inside:
            self.since.pop(key, None)
            return False
        start = self.since.setdefault(key, now)
        return now - start >= REST_S - 1e-9

    def score(self, state: RobotState, task: str) -> dict[str, bool]:
        """The subtasks achieved now. ``bring`` and ``complete`` need the object to have been grasped (held and
        lifted) since the task was set up, so an object pushed, knocked or dropped there by something else never
        counts; ``complete`` needs it (or half the marbles) resting inside the target for ``REST_S``."""
        name = self._object(task)
        tool = np.asarray(state.ee_pose[:3])
        p = self.position(name)
        start = getattr(self, "start", {}).get(name, p)
        out = {"reach": bool(np.linalg.norm(tool - self.grasp_point(name)) < 0.05)}
        out["grasp"] = bool(self.holding(name) and p[2] > start[2] + 0.03)
        if out["grasp"]:
            self.taken.add(name)
        taken = name in self.taken
        t = self._target(task)
        # placed: resting wholly inside the target's real volume (or upright on the tray, all of it) for REST_S
        # with the gripper open; poured: at least half the marbles resting inside the target's volume for REST_S
        if task == "pick-banana":
            out["bring"] = taken and bool(np.linalg.norm(p[:2] - t[:2]) < 0.12)
            placed = self._contained(name, "basket")
        elif task in ("pick-fruit-basket", "pick-cereal"):
            out["bring"] = taken and self._within(self._local(p, "tray")[:2], tuple(TRAY_HALF))
            placed = self._on_tray(name)
        else:
            target = "bowl" if task == "pour-cereal" else "coffee"
            out["bring"] = taken and bool(np.linalg.norm(p[:2] - t[:2]) < 0.12 and p[2] > t[2] + 0.03)
            # poured: out of the blue cup (the full cup set down in the bowl is not a pour), in the target, landed
            resting = self._poured(target)
            brought = self._brought(name, out["bring"])
            out["complete"] = self._rested(task, brought and bool(self.marble_ids)
                                           and resting * 2 >= len(self.marble_ids), state.t)
            return out
        opened = not self.holding(name) and state.gripper > GRIPPER_OPEN
        brought = self._brought(name, out["bring"])
        out["complete"] = self._rested(task, brought and placed and opened and self._at_rest(self.bodies[name]),
                                       state.t)
        return out

    def _poured(self, target: str) -> int:
        """How many marbles rest inside ``target``'s volume, out of the blue cup (``_near_cup``). The target's and
        the cup's poses are read once for all the marbles (per marble they were a tenth of a pour's scoring)."""
        frame, cup = self._frame(target), self.position("cup")
        positions = [np.asarray(self.sim.getBasePositionAndOrientation(m)[0]) for m in self.marble_ids]
        return sum(self._inside(p, target, frame) and not _in_reach(p, cup)
                   and self._at_rest(m, MARBLE_REST_SPEED) for m, p in zip(self.marble_ids, positions))

    def _brought(self, name: str, now: bool) -> bool:
        """Whether ``name`` was brought to its target (after its grasp) at some step since the task's set-up."""
        if now:
            self.brought.add(name)
        return name in self.brought

    # -- language and the expert -------------------------------------------------------------------------------
    def annotations(self, task: str) -> list[str]:
        return list(ANNOTATIONS[task])

    def requests(self, task: str) -> list[str]:
        return list(REQUESTS[task])

    def expert(self, robot, task: str, style: str, rng):  # type: ignore[no-untyped-def]
        from .expert import PandaExpert

        return PandaExpert(robot, self, task, style, rng, wander=self.config.expert_wander)
