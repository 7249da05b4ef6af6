"""The simulated person: it sees a person's view only, learns what its inputs do by practice, and plans from the
task's sheet. A point world whose physics is a few lines holds the behaviour; a Panda session holds the contract
(nothing privileged is read, on the real loop)."""
from __future__ import annotations

import ast
import json
import math
import sys
from pathlib import Path

import lila_simuser
import numpy as np
import pytest
from lila_simuser.config import SimUserConfig
from lila_simuser.forward import ForwardModel
from lila_simuser.person import SimPerson

from lila_core import clock
from lila_core.view import Look, Opening, Part, Seen, TaskSheet

TURN = np.array([[math.cos(1.0), -math.sin(1.0), 0.0], [math.sin(1.0), math.cos(1.0), 0.0], [0.0, 0.0, 1.0]])


def test_the_forward_model_learns_a_map_it_was_never_told():
    rng = np.random.default_rng(0)
    model = ForwardModel()
    for _ in range(300):
        x, u = rng.normal(0, 0.5, 7), rng.uniform(-1, 1, 2)
        model.observe(("x-y", None), x, u, np.r_[TURN[:, :2] @ u * 0.1, 0, 0, 0] + rng.normal(0, 0.005, 6))
    asked = np.array([[1.0, 0.0], [0.0, -0.6]])
    motion, support = model.predict(("x-y", None), np.zeros(7), asked)
    want = (TURN[:, :2] @ asked.T).T * 0.1
    assert np.all(np.linalg.norm(motion[:, :3] - want, axis=1) < 0.15 * np.linalg.norm(want, axis=1))
    assert np.all(support > 0)
    _, none = model.predict(("z-roll", None), np.zeros(7), asked)  # another mode: never seen
    assert np.all(none == 0)


def test_a_dead_mans_handle_is_learned_as_one():
    """Any deflection drives the same way (the imitation policy): a model linear in the input alone could not say
    so; the person's can."""
    rng = np.random.default_rng(1)
    model = ForwardModel()
    way = np.array([0.05, -0.02, 0.0])
    for _ in range(200):
        u = rng.uniform(-1, 1, 1)
        model.observe((None, "t"), rng.normal(0, 0.3, 7), u, np.r_[way * abs(u[0]), 0, 0, 0])
    motion, _ = model.predict((None, "t"), np.zeros(7), np.array([[-1.0], [1.0]]))
    assert np.allclose(motion[:, :3], way, atol=0.01)


class PointWorld:
    """A person's view of a point tool at a table: the stick moves it at 0.2 m/s through a turn the person is not
    told; a box is held when the gripper closes within 1.5 cm of it (``takes`` says which grasps hold) and goes
    where the tool goes; a released box drops to the table."""

    def __init__(self, takes=(True,)):
        self.tool, self.box, self.bin = np.array([0.0, 0.0, 0.2]), np.array([0.3, 0.0, 0.0]), np.array([0.3, 0.3, 0.0])
        self.closed, self.held, self.takes, self.grasps, self.t, self.typed = False, False, list(takes), 0, 0.0, []
        self.task = "box-in-bin"

    def sheet(self):
        return TaskSheet(task="box-in-bin", kind="place", object="box", hold=Part("middle", (0.0, 0.0, 0.0)),
                         target="bin", opening=Opening((0.0, 0.0, 0.0), (0.0, 0.0, 0.05), (0.06, 0.06)),
                         words="Put the box in the bin.", height=0.02, bottom=0.0)

    axes = 3

    def look(self):
        return Look(t=self.t, q=tuple(self.tool), tool=(*self.tool, 1.0, 0.0, 0.0, 0.0), gripper=0.0 if self.closed
                    else 0.08, gripper_closed=self.closed, objects={"box": Seen(tuple(self.box)),
                                                                   "bin": Seen(tuple(self.bin))})

    def submit_instruction(self, text):
        self.typed.append(text)

    def step(self, frame, dt=0.05):
        if "gripper" in frame.events:
            self.closed = not self.closed
            if self.closed:
                self.grasps += 1
                near = np.linalg.norm(self.box - self.tool) < 0.015
                self.held = near and self.takes[min(self.grasps - 1, len(self.takes) - 1)]
            else:
                self.held = False
        self.tool = self.tool + TURN @ np.asarray(frame.axes, dtype=float) * 0.2 * dt
        self.tool[2] = max(0.0, self.tool[2])
        if self.held:
            self.box = self.tool.copy()
        else:
            self.box[2] = 0.0
        self.t += dt


def test_a_cup_is_tipped_away_from_its_handle():
    """The pour tips the cup's top toward its lip, the rim opposite the handle, whichever way the cup stands: first
    on its side (the person's own first guess, not the expert's tilt), then, while the marbles stay in, further,
    to nearly upside down."""
    from lila_panda_bullet.scene import HOLD, LIP, OPENINGS
    from lila_simuser.plan import MOST_TIP, TaskPlan, rotation

    sheet = TaskSheet(task="pour", kind="pour", object="cup", target="bowl", opening=OPENINGS["bowl"], words="",
                      hold=HOLD["cup"], mouth=LIP, contents="marble-")
    for yaw in (0.0, 1.2, -2.5):
        turned = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
        look = Look(t=0.0, q=(0.0,) * 7, tool=(0.5, 0.0, 0.2, 1.0, 0.0, 0.0, 0.0), gripper=0.0, gripper_closed=True,
                    objects={"cup": Seen((0.5, 0.0, 0.0), turned), "bowl": Seen((0.6, -0.2, 0.0))})
        plan = TaskPlan(sheet, SimUserConfig())
        plan.carried = rotation(look.tool[3:7])
        tip = plan._tipped(look) @ plan.carried.T  # the turn applied to the cup
        up = tip @ np.array([0.0, 0.0, 1.0])
        handle = rotation(turned) @ np.asarray(HOLD["cup"].offset) * [1, 1, 0]
        assert float(np.dot(up[:2], handle[:2])) < -0.8 * np.linalg.norm(handle[:2])  # away from the handle
        assert abs(up[2]) < 0.05  # on its side
        plan.tip = MOST_TIP
        up = plan._tipped(look) @ plan.carried.T @ np.array([0.0, 0.0, 1.0])
        assert float(np.dot(up[:2], handle[:2])) < 0 and up[2] < -0.9  # the furthest it goes: nearly over


def drive(person, world, seconds, sim):
    for _ in range(int(seconds * 20)):
        sim.t = world.t
        world.step(person.read())


def practised(seed=2, takes=(True,), practice_s=60.0):
    person = SimPerson(SimUserConfig(seed=seed, axes=3, tries=3))
    sim = clock.SimClock()
    with clock.use(sim):
        person.practising = True
        for k in range(int(practice_s // 20)):  # attempts in fresh worlds, as practice runs them
            world = PointWorld()
            world.t = sim.t = 100.0 * (k + 1)
            person.attach(world)
            person.open()
            drive(person, world, 20, sim)
        person.practising = False
        world = PointWorld(takes)
        world.t = sim.t = 1000.0
        person.attach(world)
        person.open()
        start = world.t
        while world.t - start < 60 and not (person.plan and person.plan.finished()):
            drive(person, world, 1, sim)
    return person, world


def test_a_practised_person_puts_the_box_in_the_bin():
    person, world = practised()
    assert np.linalg.norm(world.box[:2] - world.bin[:2]) < 0.06 and world.box[2] == 0.0 and not world.held
    assert world.grasps == 1
    now = person.looks[-1]
    motion, _ = person.model.predict((None, person.view.task), world.tool, np.array([[1.0, 0.0, 0.0]]),
                                     person.frames[now.t])
    assert np.linalg.norm(motion[0, :3] - TURN[:, 0] * 0.2) < 0.06  # it learned the turn it was never told
    assert person.model.frame(None) == "world"  # the motion is the world's: no other frame predicts it better


def test_a_grasp_that_does_not_take_is_seen_and_tried_again():
    person, world = practised(takes=(False, True))
    assert world.grasps == 2  # it saw the box stay behind as the hand rose, opened and came again
    assert np.linalg.norm(world.box[:2] - world.bin[:2]) < 0.06


#: what a person at the robot cannot see: the expert's waypoints, the physics' grasp, the controller's previews,
#: and the session's parts themselves
PRIVILEGED = {"subgoals", "held", "holding", "gripped", "grasped", "grasp_point", "preview", "preview_each",
              "preview_many", "robot", "scene", "controller", "createConstraint", "SessionContext", "_loop"}


def _source(module: str) -> ast.Module:
    return ast.parse((Path(lila_simuser.__file__).parent / module).read_text())


def _names(tree: ast.Module) -> set[str]:
    """Every attribute, name and imported name a module's code mentions."""
    names = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
    names |= {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    return names | {a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) for a in n.names}


@pytest.mark.parametrize("module", ["person.py", "plan.py", "forward.py", "geometry.py"])
def test_the_person_never_names_anything_privileged(module):
    assert not _names(_source(module)) & PRIVILEGED


#: all that the practice code may touch of the world it is handed, which it passes whole to the core's loop
PRACTICE_USES = {"robot", "scene", "controller", "tasks", "requests", "control_hz", "can_teleport", "close",
                 "needs_language"}


def test_practice_touches_only_what_it_needs_of_its_world():
    """Practice is handed a world of its own (robot, scene, controller) to run the core's loop in: apart from the
    world's parts themselves it may read the scene's task names and phrasings, the robot's rate, and whether the
    controller takes language, nothing privileged, and it builds no controller or device of its own."""
    tree = _source("practice.py")
    assert not (_names(tree) & PRIVILEGED) - PRACTICE_USES
    world_reads = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)
                   and isinstance(n.value, ast.Attribute) and isinstance(n.value.value, ast.Name)
                   and n.value.value.id == "world"}
    assert world_reads <= PRACTICE_USES, world_reads - PRACTICE_USES
    loops = [c for c in ast.walk(tree) if isinstance(c, ast.Call) and getattr(c.func, "id", "") == "ControlLoop"]
    assert len(loops) == 1 and [ast.unparse(a) for a in loops[0].args[:3]] == [
        "world.robot", "device", "world.controller"]  # the person itself, with the method under practice


def _forbid(monkeypatch, calls):
    """Make the expert's waypoints, the physics' grasp (its constraint, ``held``, ``holding``), the grasp points
    and every controller preview raise when code of the simulated-user plugin reads them (the scene and the
    loop still use them for scoring)."""
    from lila_latent.controller import LearnedController
    from lila_panda_bullet.scene import BreakfastScene

    def from_the_person() -> bool:  # up the stack: the plugin, or core code it called; not the loop's own
        frame = sys._getframe(2)  # scoring in a practice world the plugin runs (the loop's frame comes first)
        while frame is not None:
            name = frame.f_code.co_filename
            if "lila_simuser" in name:
                return True
            if name.endswith(str(Path("lila_core", "loop.py"))):
                return False
            frame = frame.f_back
        return False

    def refuse(name, original):
        def call(*args, **kwargs):
            if from_the_person():
                calls.append(name)
                raise AssertionError(f"{name} read by the simulated-user plugin")
            return original(*args, **kwargs)
        return call

    for name in ("subgoals", "held", "grasp_point", "holding"):
        monkeypatch.setattr(BreakfastScene, name, refuse(name, getattr(BreakfastScene, name)))
    for name in ("preview", "preview_each", "preview_many"):
        monkeypatch.setattr(LearnedController, name, refuse(name, getattr(LearnedController, name)))

    def get(self):
        if from_the_person():
            calls.append("gripped")
            raise AssertionError("the grasp's constraint read by the simulated-user plugin")
        return self.__dict__.get("_gripped")

    def put(self, value):
        self.__dict__["_gripped"] = value

    monkeypatch.setattr(BreakfastScene, "gripped", property(get, put), raising=False)


@pytest.mark.slow
def test_on_the_panda_the_person_reads_no_subgoal_constraint_or_preview(tmp_path, monkeypatch, capsys):
    """The real loop and scene, with the expert's waypoints, the physics' grasp (``held``, ``holding``) and
    every preview made to fail if called: the practised person still practises, types its request and acts;
    the oracle, given the same session, trips the check (so the check can fail)."""
    from lila_core.cli.run import main

    calls: list[str] = []
    _forbid(monkeypatch, calls)
    folder = tmp_path / "s"
    code = main(["--robot", "panda-bullet", "--input", "sim-user", "--set", "input.practice_s=20", "--set",
                 "input.request=put the banana in the basket", "--duration", "8", "--fast", "--seed", "1",
                 "--set", "log.pictures=false", "--log", str(folder), "--json"])
    summary = json.loads(capsys.readouterr().out)
    assert code == 0 and summary["ended_by"] == "duration" and calls == []
    steps = [json.loads(line) for line in (folder / "steps.jsonl").read_text().splitlines()]
    assert sum(any(s["axes"] or ()) for s in steps) > 20
    main(["--robot", "panda-bullet", "--input", "sim-user", "--set", "input.preset=oracle", "--set",
          "input.request=put the banana in the basket", "--duration", "2", "--fast", "--set", "log.pictures=false",
          "--log", str(tmp_path / "o"), "--json"])
    assert calls  # the oracle reads them


def test_an_object_that_turns_with_the_hand_is_seen_as_held():
    """Held is judged in the hand's frame: a banana that turns with a rolling hand still follows it; one left behind
    as the hand turns and moves away does not."""
    from lila_panda_bullet.scene import HOLD, OPENINGS
    from lila_simuser.plan import TaskPlan

    sheet = TaskSheet(task="pick", kind="place", object="banana", target="basket", opening=OPENINGS["basket"],
                      words="", hold=HOLD["banana"])
    plan = TaskPlan(sheet, SimUserConfig())
    hand = np.array([0.5, 0.0, 0.1])
    plan.closed_at = (None, hand, 0.0)
    basket = Seen((0.3, 0.3, 0.0))

    def look(yaw, tool, banana):
        turned = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
        return Look(t=0.0, q=(0.0,) * 7, tool=(*tool, *turned), gripper=0.0, gripper_closed=True,
                    objects={"banana": Seen(tuple(banana)), "basket": basket})

    sits = np.array([0.04, 0.0, -0.01])  # where it sits in the hand, off the tool point
    assert plan.follows(look(0.0, hand, hand + sits))
    turned = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]) @ sits  # a quarter turn of the hand
    assert plan.follows(look(math.pi / 2, hand + [0.0, 0.1, 0.0], hand + [0.0, 0.1, 0.0] + turned))
    assert not plan.follows(look(math.pi / 2, hand + [0.0, 0.1, 0.0], hand + sits))  # left where it was


def test_above_the_part_is_a_span_of_heights():
    from lila_simuser.plan import Goal

    goal = Goal("tool", np.array([0.5, 0.0, 0.02]), rise=(0.04, 0.15))
    over = np.array([[0.5, 0.0, 0.07], [0.5, 0.0, 0.16], [0.5, 0.0, 0.17], [0.53, 0.04, 0.1], [0.5, 0.0, 0.03]])
    assert np.allclose(goal.off(over), [0.0, 0.0, 0.0, 0.05, 0.03])  # anywhere 4-15 cm over it is there


def test_what_practice_leaves_is_what_an_episode_recalls():
    """state() -> load() keeps every prediction; past its limit the model forgets its oldest observations."""
    from lila_simuser.stick import candidates

    stick = np.array(candidates(2, 16))
    rng = np.random.default_rng(1)
    model = ForwardModel(limit=300)
    for _ in range(400):
        u = stick[rng.integers(len(stick))]
        model.observe(("x-y", None), rng.normal(0, 0.3, 7), u, np.r_[u, 0.0, 0.0, 0.0, 0.0] * 0.1)
    assert len(model.memory["x-y"].arrays()[0]) == 300
    again = ForwardModel(limit=300)
    again.load(model.state())
    x = rng.normal(0, 0.3, 7)
    for a, b in zip(model.predict(("x-y", None), x, stick), again.predict(("x-y", None), x, stick)):
        assert np.allclose(a, b, atol=1e-12)
    assert np.allclose(model.predict(("x-y", None), x, stick)[0][:, :2], stick * 0.1, atol=0.02)


def _reachable(root, limit: int = 20000):  # type: ignore[no-untyped-def]
    """Every object reachable from ``root`` by attributes, containers and closures (what code holding it could
    get to), modules and classes aside."""
    import gc
    import types

    seen, todo, out = {id(root)}, [root], []
    while todo and len(out) < limit:
        obj = todo.pop()
        out.append(obj)
        for ref in gc.get_referents(obj):
            if isinstance(ref, (types.ModuleType, type)) or id(ref) in seen:
                continue
            seen.add(id(ref))
            todo.append(ref)
    return out


def test_the_person_s_view_holds_no_path_back_to_the_session():
    """In a real session the person is shown what it sees; nothing reachable from its view is the loop, the
    robot, the scene or the controller (before, the view held the loop one attribute away)."""
    from lila_core import Controller, RobotBackend, Scene
    from lila_core.assemble import robot_and_scene
    from lila_core.cli.common import load_plugins
    from lila_core.loop import ControlLoop, LoopOptions
    from lila_core.session import MemoryLog
    from lila_core.setups import build_section

    registry = load_plugins(report=False).registry
    robot, scene, hz = robot_and_scene(registry, "cross", None)
    try:
        controller = build_section(registry, "controller", "controllers", {"type": "direct"}).build()
        person = build_section(registry, "input", "inputs", {"type": "sim-user", "practice_s": 0}).build()
        loop = ControlLoop(robot, person, controller, LoopOptions(control_hz=hz, fast=True, duration_s=2.0, task="up",
                                                                  fixed_task=True), scene=scene,
                           session_log=MemoryLog())
        loop.run()
        look = person.view.look()
        assert look.t > 1.0 and person.view.task == "up" and set(look.objects)  # it was shown the session
        reached = _reachable(person.view)
        assert not [o for o in reached if isinstance(o, (ControlLoop, RobotBackend, Scene, Controller))]
        assert any(isinstance(o, type(look)) for o in reached)  # the walk does reach what it was shown
    finally:
        robot.close()


class _Sheetless:
    """A view with nothing to do: enough for _perceive, which asks the sheet for a container's contents."""

    task = None

    def sheet(self):
        return TaskSheet(task="t", kind="pour", object="cup", target="bowl", words="", contents="marble-",
                         opening=Opening((0, 0, 0), (0, 0, 0.1), (0.05,)))


def _looked(objects: dict, closed: bool = False, tool=(0.5, 0.0, 0.3, 0.0, 0.0, 0.0, 1.0), eye=None,
            t: float = 0.0) -> Look:
    return Look(t=t, q=(0.0,) * 7, tool=tool, gripper=0.0, gripper_closed=closed, objects=objects, eye=eye)


def test_depth_along_the_line_of_sight_is_judged_worse_than_across_it():
    person = SimPerson(SimUserConfig(seed=3))
    person.view, person.remembered, person.misjudged = _Sheetless(), {}, {}
    eye, point = np.array([1.5, -0.7, 0.9]), np.array([0.5, 0.0, 0.1])
    seen = np.array([person._perceive(_looked({"box": Seen(tuple(point))}, eye=tuple(eye), t=10.0 * i))
                     .objects["box"].position for i in range(2000)]) - point  # looks far apart: each misjudged anew
    sight = (point - eye) / np.linalg.norm(point - eye)
    along = seen @ sight
    across = np.linalg.norm(seen - along[:, None] * sight, axis=1) / math.sqrt(2)  # per direction across
    assert np.std(along) == pytest.approx(3.0 * 0.002, rel=0.1)
    assert np.sqrt(np.mean(across ** 2)) == pytest.approx(0.002, rel=0.1)


@pytest.mark.parametrize("drift_s", [1.0, 0.0])
def test_a_still_thing_looks_still_while_its_place_is_misjudged(drift_s):
    """A misjudgement drifts over see_drift_s: looked at 20 times a second, a still box's seen place moves little
    from one look to the next (with each look misjudged afresh, by sqrt(2) of the error), while over a long watch
    its error keeps the same spread."""
    person = SimPerson(SimUserConfig(seed=4, see_drift_s=drift_s))
    person.view, person.remembered, person.misjudged = _Sheetless(), {}, {}
    seen = np.array([person._perceive(_looked({"box": Seen((0.5, 0.0, 0.1))}, t=0.05 * i)).objects["box"].position
                     for i in range(20000)]) - (0.5, 0.0, 0.1)
    steps = np.std(np.diff(seen, axis=0))
    assert np.std(seen) == pytest.approx(0.002, rel=0.15)
    if drift_s:
        assert steps == pytest.approx(math.sqrt(2 * (1 - math.exp(-0.05 / drift_s))) * 0.002, rel=0.1)
    else:
        assert steps == pytest.approx(math.sqrt(2) * 0.002, rel=0.1)


def test_what_it_cannot_see_is_remembered_and_moves_with_the_hand_that_holds_it():
    person = SimPerson(SimUserConfig(seed=1, see_noise_m=0.0, see_noise_rad=0.0))
    person.view, person.remembered, person.misjudged = _Sheetless(), {}, {}
    person._perceive(_looked({"box": Seen((0.6, 0.0, 0.0)), "marble-0": Seen((0.5, 0.0, 0.05))}))
    now = person._perceive(_looked({}))  # both hidden now: the box where it was, the marble not counted
    assert now.objects["box"].position == pytest.approx((0.6, 0.0, 0.0)) and "marble-0" not in now.objects
    person._perceive(_looked({"box": Seen((0.5, 0.0, 0.22))}, closed=True))  # in the closed hand, 8 cm below
    carried = person._perceive(_looked({}, closed=True, tool=(0.2, 0.1, 0.4, 0.0, 0.0, 0.0, 1.0)))
    assert carried.objects["box"].position == pytest.approx((0.2, 0.1, 0.32))  # carried along, unseen
    dropped = person._perceive(_looked({}, closed=False, tool=(0.0, 0.1, 0.4, 0.0, 0.0, 0.0, 1.0)))
    assert dropped.objects["box"].position == pytest.approx((0.2, 0.1, 0.32))  # let go: where it was last


def test_on_the_panda_what_is_in_the_opaque_cup_or_covered_is_not_seen():
    """The breakfast scene's two views (the angled camera and the one from above): a marble low in the blue cup
    is hidden by its walls, one on the open table is seen; the banana under a box over it is hidden."""
    from lila_core.assemble import robot_and_scene
    from lila_core.cli.common import load_plugins

    robot, scene, _ = robot_and_scene(load_plugins(report=False).registry, "breakfast", None)
    try:
        robot.reset(0)
        scene.reset(0)
        scene.arrange("pour-coffee")
        hidden = scene.hidden()
        marbles = {n: s.position[2] for n, s in scene.visible().items() if n.startswith("marble-")}
        assert min(marbles, key=marbles.get) in hidden  # the lowest: under the others and behind the walls
        assert len(hidden) < len(marbles)  # from above, the top of the heap shows
        sim = scene.sim
        name = sorted(hidden)[0]
        sim.resetBasePositionAndOrientation(scene.marble_ids[int(name.split("-")[1])], (0.7, -0.3, 0.02),
                                            (0, 0, 0, 1))
        assert name not in scene.hidden()  # out on the table: seen
        banana = np.array(scene.visible()["banana"].position)
        assert "banana" not in scene.hidden()
        lid = sim.createMultiBody(0, sim.createCollisionShape(sim.GEOM_BOX, halfExtents=(0.12, 0.12, 0.12)),
                                  basePosition=tuple(banana))
        assert "banana" in scene.hidden()  # covered from both views
        sim.removeBody(lid)
    finally:
        robot.close()


def test_a_simulated_person_with_no_task_to_learn_is_refused_not_left_waiting(tmp_path, capsys):
    """End-effector control reads no instruction: a simulated person's request would ground to no task and it
    would wait for ever (a newcomer's `--controller endeff --input sim-user` ran 20,000 steps and was killed).
    The setup is refused at once with the field to give; with the task it runs."""
    from lila_core.cli.run import main

    code = main(["--controller", "endeff", "--input", "sim-user", "--fast", "--log", str(tmp_path / "a")])
    assert code == 2 and "--set session.task=NAME (pick-banana" in capsys.readouterr().err
    # an instruction given is said to be unread too (a newcomer took the refusal for one of the instruction)
    code = main(["--controller", "endeff", "--input", "sim-user", "--fast", "--instruction", "put the banana in the "
                 "basket", "--log", str(tmp_path / "a")])
    assert code == 2 and "reads no instruction (nor --instruction's)" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()  # refused before anything was written
    code = main(["--controller", "lila", "--input", "sim-user", "--fast", "--log", str(tmp_path / "b")])
    assert code == 2 and "has no request to make: give one with --instruction TEXT" in capsys.readouterr().err
    code = main(["--controller", "endeff", "--input", "sim-user", "--set", "input.practice_s=0", "--set",
                 "session.task=pick-banana", "--duration", "1", "--fast", "--set", "log.pictures=false", "--log",
                 str(tmp_path / "c")])
    assert code == 0


@pytest.mark.slow
def test_a_simulated_person_s_session_with_no_bound_ends(cli, tmp_path):
    """Nobody is at the terminal to end a simulated person's session: without --duration or --steps it ends as the
    default one does, at the task's completion or after 60 s (a newcomer's `--input sim-user --fast` ran 2,790
    simulated seconds, 92 MB, until it was killed; here a session that does not end fails by the timeout)."""
    res = cli("lila-run", "--controller", "endeff", "--input", "sim-user", "--set", "input.practice_s=0", "--set",
              "session.task=pick-banana", "--fast", "--set", "log.pictures=false", "--log", str(tmp_path / "s"),
              "--json", timeout=240)
    assert res.returncode == 0 and "ends when the task is complete, or after 60 s" in res.stderr, res.stderr
    summary = json.loads(res.stdout)
    assert summary["duration_s"] <= 60.0 + 1e-6 and summary["ended_by"] in ("complete", "duration"), summary
