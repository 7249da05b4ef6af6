"""Registers the endeff controller."""
import lila_core

from .controller import EndEffConfig, EndEffController


@lila_core.hookimpl
def register_controllers(register):
    register("endeff", EndEffController, config=EndEffConfig)
