"""Registers the joystick input."""
import lila_core

from .device import JoystickInput
from .mapping import JoystickConfig


@lila_core.hookimpl
def register_inputs(register):
    register("joystick", JoystickInput, config=JoystickConfig)
