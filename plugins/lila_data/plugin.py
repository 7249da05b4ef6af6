"""Adds `lila demos`, `lila import-lila` and `lila export`."""
import lila_core


@lila_core.hookimpl
def register_commands(cli):
    from . import demos_command, export_command, import_command

    demos_command.add(cli)
    import_command.add(cli)
    export_command.add(cli)
