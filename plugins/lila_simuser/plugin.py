"""Registers the sim-user input."""
import lila_core

from .user import SimUser, SimUserConfig


@lila_core.hookimpl
def register_inputs(register):
    register("sim-user", SimUser, config=SimUserConfig)
