"""What every command shares: logging to stderr, JSON to stdout, and errors mapped to exit codes."""
from __future__ import annotations

import json
import logging
import os
import sys
import traceback
from collections.abc import Callable

from ..errors import ConfigError, LilaError
from ..plugins import PluginManager
from ..scene import Scene
from ..session import jsonable

EXIT_OK, EXIT_RUNTIME, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


class _LineFormatter(logging.Formatter):
    """On a terminal every log line first clears the line it lands on: a session's live status line is
    rewritten in place there, and a log line written over it would leave the two mixed."""

    def format(self, record: logging.LogRecord) -> str:
        return "\r\033[K" + super().format(record)


def setup_logging(verbose: bool = False, quiet: bool = False) -> None:
    level = logging.DEBUG if verbose else logging.WARNING if quiet else logging.INFO
    # our own loggers at the chosen level; libraries only warn
    logging.basicConfig(stream=sys.stderr, level=logging.DEBUG if verbose else logging.WARNING,
                        format="%(name)s: %(message)s", force=True)
    if getattr(sys.stderr, "isatty", lambda: False)():
        for handler in logging.getLogger().handlers:
            handler.setFormatter(_LineFormatter("%(name)s: %(message)s"))
    logging.getLogger("lila").setLevel(level)


def print_json(value: object) -> None:
    sys.stdout.write(json.dumps(jsonable(value), indent=2, allow_nan=False) + "\n")
    sys.stdout.flush()


def load_plugins(report: bool = True) -> PluginManager:
    """Load every plugin; broken ones are reported on stderr, one line each."""
    manager = PluginManager()
    if report:
        for line in manager.errors:
            print(line, file=sys.stderr)
    return manager


def guarded(prog: str, body: Callable[[], int]) -> int:
    """Run a command body: ConfigError -> 2, LilaError -> 1, Ctrl-C -> 130; a traceback only with LILA_DEBUG=1."""
    try:
        return body()
    except ConfigError as exc:
        for problem in exc.problems:
            print(f"{prog}: error: {problem}", file=sys.stderr)
        return EXIT_USAGE
    except LilaError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return EXIT_RUNTIME
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # the last line of defence: one line, not a traceback
        if os.environ.get("LILA_DEBUG"):
            traceback.print_exc()
        print(f"{prog}: internal error: {type(exc).__name__}: {exc} (set LILA_DEBUG=1 for the traceback)",
              file=sys.stderr)
        return EXIT_RUNTIME


def scene_tasks(scene: Scene, text: str) -> tuple[str, ...]:
    """The tasks a tool's ``--tasks`` names: ``all``, or a comma-separated list of the scene's tasks."""
    if text == "all":
        return tuple(scene.tasks)
    tasks = tuple(t.strip() for t in text.split(",") if t.strip())
    unknown = [t for t in tasks if t not in scene.tasks]
    if unknown or not tasks:
        raise ConfigError(f"--tasks: unknown task(s) {', '.join(unknown) or text!r}; available: "
                          f"{', '.join(scene.tasks)}")
    return tasks
