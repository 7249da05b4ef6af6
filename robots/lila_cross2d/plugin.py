"""Registers the cross2d robot and the cross scene."""
import lila_core

from .robot import Cross2D, Cross2DConfig
from .scene import CrossConfig, CrossScene


@lila_core.hookimpl
def register_robots(register):
    register("cross2d", Cross2D, config=Cross2DConfig)


@lila_core.hookimpl
def register_scenes(register):
    register("cross", CrossScene, config=CrossConfig)
