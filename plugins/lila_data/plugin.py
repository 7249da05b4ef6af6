"""Adds `lila demos` and `lila import-lila`."""
import lila_core


@lila_core.hookimpl
def register_commands(cli):
    from . import demos_command, import_command

    demos_command.add(cli)
    import_command.add(cli)
