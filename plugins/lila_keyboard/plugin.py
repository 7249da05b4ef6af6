"""Registers the keyboard input."""
import lila_core

from .device import KeyboardConfig, KeyboardInput


@lila_core.hookimpl
def register_inputs(register):
    register("keyboard", KeyboardInput, config=KeyboardConfig)
