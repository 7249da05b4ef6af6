"""Registers the panda-bullet robot and the breakfast scene."""
import lila_core


def _robot(config):  # type: ignore[no-untyped-def]
    from .robot import PandaBullet

    return PandaBullet(config)


def _scene(config):  # type: ignore[no-untyped-def]
    from .scene import BreakfastScene

    return BreakfastScene(config)


_scene.default_robot = "panda-bullet"


@lila_core.hookimpl
def register_robots(register):
    from .config import PandaConfig

    register("panda-bullet", _robot, config=PandaConfig)


@lila_core.hookimpl
def register_scenes(register):
    from .config import BreakfastConfig

    register("breakfast", _scene, config=BreakfastConfig)
