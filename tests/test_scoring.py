"""Scoring that holds, on the breakfast scene with real physics: a success is an object the gripper grasped, resting
wholly inside the target's real volume (in the target's own frame) for a second with the gripper open, or half the
marbles resting inside the cup, never a banana still falling, a release that misses, marbles in flight, an object
half off the tray or upside down, or one the gripper never held. The simulated person, from the poses it sees,
judges the placings the same way."""
from __future__ import annotations

import math

import numpy as np
import pytest
from lila_simuser.config import SimUserConfig
from lila_simuser.plan import TaskPlan

from lila_core import Command
from lila_core.assemble import robot_and_scene
from lila_core.plugins import PluginManager
from lila_core.view import Look

pytestmark = pytest.mark.slow
#: each task's object, where the open fingers close on it at the hand (in its frame) and its turn about z there:
#: at the home pose the fingers close along world y, across the banana, the bowl's wall, the turned basket's
#: handle bar, the cup's handle
GRIP = {"pick-banana": ("banana", (0.0, 0.0, 0.0), 0.0),
        "pick-fruit-basket": ("basket", (-0.092, 0.0, 0.077), math.pi / 2),
        "pick-cereal": ("bowl", (0.0, 0.065, 0.03), 0.0), "pour-cereal": ("cup", (0.0, 0.042, 0.05), 0.0),
        "pour-coffee": ("cup", (0.0, 0.042, 0.05), 0.0)}


@pytest.fixture(scope="module")
def breakfast():
    robot, scene, hz = robot_and_scene(PluginManager().registry, "breakfast", None)
    yield robot, scene, hz
    robot.close()


def _step(breakfast, closed: bool) -> None:  # type: ignore[no-untyped-def]
    robot, _, hz = breakfast
    robot.apply(Command(joint_velocity=np.zeros(7), gripper=closed))
    robot.step(1 / hz)


def _watch(breakfast, task: str, seconds: float, landed=None) -> list[bool]:  # type: ignore[no-untyped-def]
    """Step the world with the arm still and the gripper open; the task's ``complete`` at every step (and, with
    ``landed``, that check's answer at every step in ``landed_at``)."""
    robot, scene, hz = breakfast
    scores = []
    _watch.landed_at = []
    for _ in range(int(seconds * hz)):
        _step(breakfast, False)
        scores.append(scene.score(robot.state(), task)["complete"])
        if landed is not None:
            _watch.landed_at.append(bool(landed()))
    return scores


def _turn(scene, yaw: float = 0.0, roll: float = 0.0) -> list[float]:  # type: ignore[no-untyped-def]
    return list(scene.sim.getQuaternionFromEuler([roll, 0.0, yaw]))


def _put(scene, name: str, position, orientation=(0.0, 0.0, 0.0, 1.0),  # type: ignore[no-untyped-def]
         velocity=(0.0, 0.0, 0.0)) -> None:
    body = scene.bodies[name]
    scene.sim.resetBasePositionAndOrientation(body, list(position), list(orientation))
    scene.sim.resetBaseVelocity(body, list(velocity), [0, 0, 0])


def _at(scene, target: str, local, yaw: float = 0.0) -> tuple[list[float], list[float]]:  # type: ignore[no-untyped-def]
    """A pose given in ``target``'s frame (turned ``yaw`` about its z), in the world."""
    p, o = scene.sim.getBasePositionAndOrientation(scene.bodies[target])
    return scene.sim.multiplyTransforms(p, o, list(local), _turn(scene, yaw))


def _fresh(breakfast, task: str):  # type: ignore[no-untyped-def]
    robot, scene, _ = breakfast
    robot.reset(0)
    scene.reset(0)
    scene.arrange(task)
    return scene


def _grasped(breakfast, task: str, bring: bool = True):  # type: ignore[no-untyped-def]
    """A fresh scene whose task object the gripper really grasped: put between the open fingers at the home pose
    until closing them attaches it, scored while it is held up there (the loop scores every step), with
    ``bring`` scored once held over its target too (a score of that pose alone: no physics step), let go."""
    robot, scene, _ = breakfast
    _fresh(breakfast, task)
    name, part, yaw = GRIP[task]
    tool, o = robot.state().ee_pose[:3], _turn(scene, yaw)
    at = scene.sim.multiplyTransforms(list(tool), o, [-x for x in part], [0, 0, 0, 1])[0]
    for _ in range(10):
        _put(scene, name, at, o)
        _step(breakfast, True)
        if scene.holding(name):
            break
    assert scene.holding(name) and scene.score(robot.state(), task)["grasp"]
    if bring:
        held = scene.sim.getBasePositionAndOrientation(scene.bodies[name])
        _put(scene, name, scene._target(task) + [0.03, 0.0, 0.1], held[1])  # over the target, still held
        assert scene.score(robot.state(), task)["bring"]
        _put(scene, name, held[0], held[1])
    _step(breakfast, False)
    assert not scene.holding(name)
    return scene


def _seen_placed(breakfast, task: str) -> bool:  # type: ignore[no-untyped-def]
    """Whether the simulated person, seeing the scene now, takes the task's object as in (or on) its target."""
    robot, scene, _ = breakfast
    state = robot.state()
    look = Look(t=0.0, q=tuple(state.q), tool=tuple(state.ee_pose), gripper=state.gripper, gripper_closed=False,
                objects=scene.visible())
    return TaskPlan(scene.sheet(task), SimUserConfig()).placed(look)


def _still(scene, name: str) -> bool:  # type: ignore[no-untyped-def]
    """At rest, as scoring asks: slower than 2 cm/s and barely turning."""
    linear, angular = scene.sim.getBaseVelocity(scene.bodies[name])
    return bool(np.linalg.norm(linear) < 0.02 and np.linalg.norm(angular) < 0.5)


# -- what counts -------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("task, target, local, yaw, turned", [
    ("pick-banana", "basket", (0.02, -0.02, 0.025), math.pi / 2, math.pi / 4),  # along a turned basket's length
    ("pick-fruit-basket", "tray", (0.02, 0.06, 0.015), 0.0, 0.0),  # where the expert sets it, beside the coffee cup
    ("pick-cereal", "tray", (0.02, 0.06, 0.016), 0.0, 0.0)])
def test_each_placing_counts_once_it_has_rested_on_its_target_for_a_second(breakfast, task, target, local, yaw,
                                                                          turned):
    scene = _grasped(breakfast, task)
    name = GRIP[task][0]
    if turned:
        _put(scene, target, scene.position(target), _turn(scene, turned))
    _put(scene, name, *_at(scene, target, local, yaw))
    scores = _watch(breakfast, task, 2.5)
    assert not scores[0] and scores[-1] and scene.score(breakfast[0].state(), task)["bring"]
    assert _seen_placed(breakfast, task)


@pytest.mark.parametrize("task", ["pick-fruit-basket", "pick-cereal"])
def test_the_tray_s_opening_on_the_sheet_is_where_the_object_fits_whole(breakfast, task):
    """At each corner of the part of the tray the person is shown, the object rests on the tray clear of the coffee
    cup; a centimetre beyond its sides and far edge some of it hangs off the tray, and beyond its near edge, by the
    coffee cup, it stands in the cup."""
    scene = _grasped(breakfast, task)
    name, opening = GRIP[task][0], scene.sheet(task).opening
    lift = 0.01 + {"basket": 0.003, "bowl": 0.004}[name]  # its frame over its bottom, on the tray's top
    coffee = scene.bodies["coffee"]
    for sx in (-1, 1):
        for sy in (-1, 1):
            way = np.array([sx, sy])
            corner = np.array(opening.floor[:2]) + way * opening.inside
            _put(scene, name, _at(scene, "tray", (*(corner - way * 0.002), lift))[0])
            _watch(breakfast, task, 0.3)
            assert _still(scene, name) and scene._on_tray(name)
            assert not scene.sim.getClosestPoints(scene.bodies[name], coffee, 0.0)
            _put(scene, name, _at(scene, "tray", (*(corner + [sx * 0.01, 0.0]), lift))[0])
            assert not scene._on_tray(name)
            _put(scene, name, _at(scene, "tray", (*(corner + [0.0, sy * 0.01]), lift))[0])
            if sy > 0:
                assert not scene._on_tray(name)
            elif sx < 0:
                assert scene.sim.getClosestPoints(scene.bodies[name], coffee, 0.0)


def test_a_banana_counts_once_it_has_rested_in_the_basket_for_a_second(breakfast):
    scene = _grasped(breakfast, "pick-banana")
    basket = scene.position("basket")
    _put(scene, "banana", basket + [0.0, 0.0, 0.12])  # released 12 cm above the basket's floor, inside its walls
    banana = scene.bodies["banana"]
    scores = _watch(breakfast, "pick-banana", 3.0, lambda: scene._contained("banana", "basket")
                    and np.linalg.norm(scene.sim.getBaseVelocity(banana)[0]) < 0.02)
    landed, first = _watch.landed_at.index(True), scores.index(True)
    assert landed > 0 and first - landed >= breakfast[2] * 1.0 - 1  # a second after it landed, not before
    assert all(scores[first:])


@pytest.mark.parametrize("task, target", [("pour-coffee", "coffee"), ("pour-cereal", "bowl")])
def test_marbles_in_flight_do_not_count_and_resting_ones_do(breakfast, task, target):
    scene = _grasped(breakfast, task)
    inside = scene.position(target)
    for k, m in enumerate(scene.marble_ids):  # above the opening, within a few cm of its rim: falling
        offset = [0.012 * ((k % 3) - 1), 0.012 * ((k // 3 % 3) - 1), 0.11 + 0.02 * (k // 9)]
        scene.sim.resetBasePositionAndOrientation(m, list(inside + offset), [0, 0, 0, 1])
        scene.sim.resetBaseVelocity(m, [0, 0, 0], [0, 0, 0])
    marbles = scene.marble_ids
    scores = _watch(breakfast, task, 3.0, lambda: sum(
        scene._inside(np.asarray(scene.sim.getBasePositionAndOrientation(m)[0]), target)
        and np.linalg.norm(scene.sim.getBaseVelocity(m)[0]) < 0.1 for m in marbles) * 2 >= len(marbles))
    landed, first = _watch.landed_at.index(True), scores.index(True)
    assert landed > 0 and first - landed >= breakfast[2] * 1.0 - 1  # in flight: no; a second after landing: yes
    assert sum(scene._inside(np.asarray(scene.sim.getBasePositionAndOrientation(m)[0]), target)
               for m in scene.marble_ids) * 2 >= len(scene.marble_ids)


# -- what does not -----------------------------------------------------------------------------------------------
def test_a_pour_from_a_cup_never_brought_over_the_target_does_not_count(breakfast):
    """Grasped, but never over the bowl: marbles that end up in it (here put there) are not the task done."""
    scene = _grasped(breakfast, "pour-cereal", bring=False)
    inside = scene.position("bowl")
    for k, m in enumerate(scene.marble_ids):
        offset = [0.012 * ((k % 3) - 1), 0.012 * ((k // 3 % 3) - 1), 0.03 + 0.015 * (k // 9)]
        scene.sim.resetBasePositionAndOrientation(m, list(inside + offset), [0, 0, 0, 1])
        scene.sim.resetBaseVelocity(m, [0, 0, 0], [0, 0, 0])
    assert not any(_watch(breakfast, "pour-cereal", 2.5))
    assert sum(scene._inside(np.asarray(scene.sim.getBasePositionAndOrientation(m)[0]), "bowl")
               for m in scene.marble_ids) * 2 >= len(scene.marble_ids)  # the marbles did rest in it



def test_a_release_above_the_basket_that_falls_outside_does_not_count(breakfast):
    scene = _grasped(breakfast, "pick-banana")
    basket = scene.position("basket")
    # over the basket's near wall, moving away from it: in the air it is "above the basket", then it lands outside
    _put(scene, "banana", basket + [0.0, -0.09, 0.07], velocity=(0.0, -0.6, 0.0))
    assert not any(_watch(breakfast, "pick-banana", 3.0))
    assert not scene._contained("banana", "basket") and not _seen_placed(breakfast, "pick-banana")


@pytest.mark.parametrize("turned, along", [(math.pi / 4, 0.01), (-math.pi / 6, -0.04)])
def test_a_banana_on_the_table_beside_a_turned_basket_does_not_count(breakfast, turned, along):
    """The issue's banana: on the table along the outside of the end wall of a basket turned 45° (or -30°), its
    middle 2.4 cm outside the wall (``along`` it from the wall's centre) and within the box an unturned basket's
    inside would fill."""
    scene = _grasped(breakfast, "pick-banana")
    basket = scene.position("basket")
    _put(scene, "basket", basket, _turn(scene, turned))
    beside = np.array(_at(scene, "basket", (0.083 + 0.024, along, 0.0))[0]) * [1, 1, 0] + [0, 0, 0.016]
    _put(scene, "banana", beside, _turn(scene, turned + math.pi / 2))
    assert np.all(np.abs(beside[:2] - basket[:2]) < [0.077, 0.097])  # where an unturned basket's inside would be
    assert not any(_watch(breakfast, "pick-banana", 2.5))
    assert scene.position("banana")[2] < 0.02 and _still(scene, "banana")  # lying on the table, at rest
    assert not _seen_placed(breakfast, "pick-banana")


def test_a_banana_dropped_from_above_the_basket_that_lands_propped_on_its_wall_does_not_count(breakfast):
    """Released 20 cm over the basket, near its far wall: it lands at rest with one end on the floor and the other
    over the wall, its middle inside the walls and below the rim."""
    scene = _grasped(breakfast, "pick-banana")
    _put(scene, "banana", scene.position("basket") + [0.0, 0.06, 0.2], _turn(scene, math.pi / 2))
    assert not any(_watch(breakfast, "pick-banana", 3.0))
    assert _still(scene, "banana") and scene._inside(scene.position("banana"), "basket")
    assert not scene._contained("banana", "basket") and not _seen_placed(breakfast, "pick-banana")


@pytest.mark.parametrize("task", ["pick-cereal", "pick-fruit-basket"])
def test_an_object_resting_half_off_the_tray_does_not_count(breakfast, task):
    """Flat on the tray's far corner, its centre 3 cm inside both edges (where the simulated person set it before
    it knew what fits): the rest of it hangs over the edges."""
    scene = _grasped(breakfast, task)
    name = GRIP[task][0]
    _put(scene, name, _at(scene, "tray", (0.11, 0.15, 0.016))[0])
    assert not any(_watch(breakfast, task, 2.5))
    assert scene._upright(name) and _still(scene, name) and not _seen_placed(breakfast, task)


def test_an_upside_down_bowl_on_the_tray_does_not_count(breakfast):
    scene = _grasped(breakfast, "pick-cereal")
    _put(scene, "bowl", _at(scene, "tray", (0.02, 0.06, 0.052))[0], _turn(scene, roll=math.pi))
    assert not any(_watch(breakfast, "pick-cereal", 2.5))
    assert _still(scene, "bowl") and not _seen_placed(breakfast, "pick-cereal")


def test_a_banana_on_an_upturned_basket_does_not_count(breakfast):
    """The basket upside down on the table (standing on its handles, which rise 8.1 cm over its floor's centre), the
    banana lying on its upturned floor: over the floor's centre, below the rim's height above it, but outside."""
    scene = _grasped(breakfast, "pick-banana")
    basket = scene.position("basket") * [1, 1, 0]
    _put(scene, "basket", basket + [0, 0, 0.0815], _turn(scene, roll=math.pi))
    _put(scene, "banana", basket + [0.0, 0.0, 0.0815 + 0.003 + 0.0165])
    assert not any(_watch(breakfast, "pick-banana", 2.5))
    assert _still(scene, "banana") and not _seen_placed(breakfast, "pick-banana")


def test_an_object_the_gripper_never_grasped_does_not_count(breakfast):
    """The committed episode scored complete with ``grasp: false``: the bowl set on the tray by something other than
    the gripper does not count, nor does a grasp made before a reset or before the task was set up again."""
    robot, scene, _ = breakfast
    for before in (None, "reset", "set-up"):
        if before is None:
            _fresh(breakfast, "pick-cereal")
        else:
            _grasped(breakfast, "pick-cereal")
            if before == "reset":
                robot.reset(0)
                scene.reset(0)
            scene.arrange("pick-cereal")
        _put(scene, "bowl", _at(scene, "tray", (0.02, 0.06, 0.016))[0])
        assert not any(_watch(breakfast, "pick-cereal", 2.5)), before
        assert not scene.score(robot.state(), "pick-cereal")["bring"]
        assert _seen_placed(breakfast, "pick-cereal")  # it is on the tray: only the grasp is missing


def test_the_full_cup_set_down_in_the_bowl_is_not_a_pour(breakfast):
    scene = _grasped(breakfast, "pour-cereal")
    cup = scene.position("bowl") + [0.0, 0.0, 0.01]
    _put(scene, "cup", cup)  # upright on the bowl's floor, the marbles in it as the cup is filled
    for k, m in enumerate(scene.marble_ids):
        layer, (dx, dy) = k // 4, [(-1, -1), (1, -1), (-1, 1), (1, 1)][k % 4]
        scene.sim.resetBasePositionAndOrientation(m, list(cup + [dx * 0.011, dy * 0.011, 0.01 + 0.017 * layer]),
                                                  [0, 0, 0, 1])
        scene.sim.resetBaseVelocity(m, [0, 0, 0], [0, 0, 0])
    assert not any(_watch(breakfast, "pour-cereal", 2.5))
    assert sum(scene._inside(np.asarray(scene.sim.getBasePositionAndOrientation(m)[0]), "bowl")
               for m in scene.marble_ids) * 2 >= len(scene.marble_ids)  # inside the bowl's volume, in the cup


def test_the_cup_s_volume_is_its_own_not_a_cylinder_above_it(breakfast):
    scene = _fresh(breakfast, "pour-coffee")
    coffee = scene.position("coffee")
    assert scene._inside(coffee + [0.0, 0.0, 0.03], "coffee")
    assert not scene._inside(coffee + [0.0, 0.0, 0.078], "coffee")  # above the rim: in flight, not in the cup
    assert not scene._inside(coffee + [0.0, 0.0, 0.002], "coffee")  # in the floor, under its top
    assert not scene._inside(coffee + [0.044, 0.0, 0.03], "coffee")  # in the wall
