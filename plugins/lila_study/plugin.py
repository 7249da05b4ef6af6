"""Adds `lila study`, `lila ablation`, `lila inspect` and `lila pace`."""
import lila_core


@lila_core.hookimpl
def register_commands(cli):
    from . import ablation, commands, inspect_command, pace

    commands.add(cli)
    ablation.add(cli)
    inspect_command.add(cli)
    pace.add(cli)
