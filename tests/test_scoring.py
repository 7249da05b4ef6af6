"""Scoring that holds, on the breakfast scene with scripted motions: a success is an object resting inside the
target's real volume for a second with the gripper open (or half the marbles resting inside the cup), never a
banana that is still falling, a release that misses, or marbles in flight."""
from __future__ import annotations

import numpy as np
import pytest

from lila_core import Command
from lila_core.assemble import robot_and_scene
from lila_core.plugins import PluginManager

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def breakfast():
    robot, scene, hz = robot_and_scene(PluginManager().registry, "breakfast", None)
    yield robot, scene, hz
    robot.close()


def _watch(breakfast, task: str, seconds: float, landed=None) -> list[bool]:  # type: ignore[no-untyped-def]
    """Step the world with the arm still and the gripper open; the task's ``complete`` at every step (and, with
    ``landed``, that check's answer at every step in ``landed_at``)."""
    robot, scene, hz = breakfast
    scores = []
    _watch.landed_at = []
    for _ in range(int(seconds * hz)):
        robot.apply(Command(joint_velocity=np.zeros(7), gripper=False))
        robot.step(1 / hz)
        scores.append(scene.score(robot.state(), task)["complete"])
        if landed is not None:
            _watch.landed_at.append(bool(landed()))
    return scores


def _drop(scene, name: str, position, velocity=(0.0, 0.0, 0.0)) -> None:  # type: ignore[no-untyped-def]
    body = scene.bodies[name]
    scene.sim.resetBasePositionAndOrientation(body, list(position), [0, 0, 0, 1])
    scene.sim.resetBaseVelocity(body, list(velocity), [0, 0, 0])


def _fresh(breakfast, task: str):  # type: ignore[no-untyped-def]
    robot, scene, _ = breakfast
    robot.reset(0)
    scene.reset(0)
    scene.arrange(task)
    return scene


def test_a_banana_counts_once_it_has_rested_in_the_basket_for_a_second(breakfast):
    scene = _fresh(breakfast, "pick-banana")
    basket = scene.position("basket")
    _drop(scene, "banana", basket + [0.0, 0.0, 0.12])  # released 12 cm above the basket's floor, inside its walls
    banana = scene.bodies["banana"]
    scores = _watch(breakfast, "pick-banana", 3.0, lambda: scene._inside(scene.position("banana"), "basket")
                    and np.linalg.norm(scene.sim.getBaseVelocity(banana)[0]) < 0.02)
    landed, first = _watch.landed_at.index(True), scores.index(True)
    assert landed > 0 and first - landed >= breakfast[2] * 1.0 - 1  # a second after it landed, not before
    assert all(scores[first:])


def test_a_release_above_the_basket_that_falls_outside_does_not_count(breakfast):
    scene = _fresh(breakfast, "pick-banana")
    basket = scene.position("basket")
    # over the basket's near wall, moving away from it: in the air it is "above the basket", then it lands outside
    _drop(scene, "banana", basket + [0.0, -0.09, 0.07], velocity=(0.0, -0.6, 0.0))
    assert not any(_watch(breakfast, "pick-banana", 3.0))
    assert not scene._inside(scene.position("banana"), "basket")


def test_marbles_in_flight_do_not_count_and_resting_ones_do(breakfast):
    scene = _fresh(breakfast, "pour-coffee")
    coffee = scene.position("coffee")
    for k, m in enumerate(scene.marble_ids):  # above the cup's opening, within a few cm of its rim: falling
        offset = [0.012 * ((k % 3) - 1), 0.012 * ((k // 3 % 3) - 1), 0.11 + 0.02 * (k // 9)]
        scene.sim.resetBasePositionAndOrientation(m, list(coffee + offset), [0, 0, 0, 1])
        scene.sim.resetBaseVelocity(m, [0, 0, 0], [0, 0, 0])
    marbles = scene.marble_ids
    scores = _watch(breakfast, "pour-coffee", 3.0, lambda: sum(
        scene._inside(np.asarray(scene.sim.getBasePositionAndOrientation(m)[0]), "coffee")
        and np.linalg.norm(scene.sim.getBaseVelocity(m)[0]) < 0.1 for m in marbles) * 2 >= len(marbles))
    landed, first = _watch.landed_at.index(True), scores.index(True)
    assert landed > 0 and first - landed >= breakfast[2] * 1.0 - 1  # in flight: no; a second after landing: yes
    inside = sum(scene._inside(np.asarray(scene.sim.getBasePositionAndOrientation(m)[0]), "coffee")
                 for m in scene.marble_ids)
    assert inside * 2 >= len(scene.marble_ids)


def test_the_full_cup_set_down_in_the_bowl_is_not_a_pour(breakfast):
    scene = _fresh(breakfast, "pour-cereal")
    shift = scene.position("bowl") + [0.0, 0.0, 0.01] - scene.position("cup")
    for body in [scene.bodies["cup"], *scene.marble_ids]:  # the cup and the marbles in it, moved together
        p, o = scene.sim.getBasePositionAndOrientation(body)
        scene.sim.resetBasePositionAndOrientation(body, list(np.asarray(p) + shift), o)
    assert not any(_watch(breakfast, "pour-cereal", 2.5))
    assert sum(scene._inside(np.asarray(scene.sim.getBasePositionAndOrientation(m)[0]), "bowl")
               for m in scene.marble_ids) * 2 >= len(scene.marble_ids)  # inside the bowl's volume, in the cup


def test_the_cup_s_volume_is_its_own_not_a_cylinder_above_it(breakfast):
    scene = _fresh(breakfast, "pour-coffee")
    coffee = scene.position("coffee")
    assert scene._inside(coffee + [0.0, 0.0, 0.03], "coffee")
    assert not scene._inside(coffee + [0.0, 0.0, 0.085], "coffee")  # above the rim: in flight, not in the cup
    assert not scene._inside(coffee + [0.044, 0.0, 0.03], "coffee")  # in the wall
