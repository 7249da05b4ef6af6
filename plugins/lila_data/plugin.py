"""Adds `lila demos`, `lila import-lila` and `lila export`, and two dataset formats `Dataset.load` reads beside
its own: a LeRobot dataset and the original release's folders."""
import lila_core


@lila_core.hookimpl
def register_commands(cli):
    from . import demos_command, export_command, import_command

    demos_command.add(cli)
    import_command.add(cli)
    export_command.add(cli)


@lila_core.hookimpl
def register_datasets(register):
    from . import lerobot, release

    register("lerobot", lerobot.read)
    register("lila-release", release.read)
