"""Registers the terminal display."""
import lila_core

from .status import StatusLine, TerminalConfig


@lila_core.hookimpl
def register_displays(register):
    register("terminal", StatusLine, config=TerminalConfig)
