"""Adds `lila study` and `lila ablation`."""
import lila_core


@lila_core.hookimpl
def register_commands(cli):
    from . import ablation, commands

    commands.add(cli)
    ablation.add(cli)
