"""Adds `lila study`, `lila ablation` and `lila inspect`."""
import lila_core


@lila_core.hookimpl
def register_commands(cli):
    from . import ablation, commands, inspect_command

    commands.add(cli)
    ablation.add(cli)
    inspect_command.add(cli)
