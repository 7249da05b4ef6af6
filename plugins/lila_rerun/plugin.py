"""Registers the rerun display (``ui.type: rerun``) and ``lila view``."""
import lila_core

from .display import RerunConfig, RerunDisplay


@lila_core.hookimpl
def register_displays(register):
    register("rerun", RerunDisplay, config=RerunConfig)


@lila_core.hookimpl
def register_commands(cli):
    from . import view_command

    view_command.add(cli)
