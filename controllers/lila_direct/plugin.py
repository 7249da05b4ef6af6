"""Registers the direct controller."""
import lila_core

from .controller import DirectConfig, DirectController


@lila_core.hookimpl
def register_controllers(register):
    register("direct", DirectController, config=DirectConfig)
