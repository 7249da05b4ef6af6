"""Registers the can input."""
import lila_core

from .device import CanConfig, CanInput


@lila_core.hookimpl
def register_inputs(register):
    register("can", CanInput, config=CanConfig)
