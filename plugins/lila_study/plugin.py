"""Adds `lila study`."""
import lila_core


@lila_core.hookimpl
def register_commands(cli):
    from . import commands

    commands.add(cli)
