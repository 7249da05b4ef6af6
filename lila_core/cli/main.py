"""``lila``: the tool around the method. Built-in sub-commands plus those plugins add via ``register_commands``."""
from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from ..plugins import KINDS, PluginManager
from .common import EXIT_OK, EXIT_USAGE, guarded, load_plugins, print_json, setup_logging


class Commands:
    """What ``register_commands(cli)`` receives: ``cli.add_command(name, help=...)`` (and ``cli.add_bench``)
    return an argparse parser; set its handler with ``parser.set_defaults(handler=fn)``, ``fn(args) -> int``."""

    def __init__(self, subparsers: argparse._SubParsersAction[argparse.ArgumentParser], manager: PluginManager):
        self._sub = subparsers
        self.manager = manager
        self.names: set[str] = set()
        self.bench: argparse._SubParsersAction[argparse.ArgumentParser]  # `lila bench`'s, see build_parser

    def add_bench(self, name: str, *, help: str, description: str | None = None) -> argparse.ArgumentParser:
        """A ``lila bench NAME`` benchmark; set its handler like a command's."""
        return self.bench.add_parser(name, help=help, description=description or help)

    def add_command(self, name: str, *, help: str, description: str | None = None) -> argparse.ArgumentParser:
        if name in self.names:
            raise ValueError(f"command {name!r} is already defined")
        self.names.add(name)
        p = self._sub.add_parser(name, help=help, description=description or help)
        p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
        p.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors on stderr")
        return p


def _plugins(manager: PluginManager) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        if args.json:
            print_json([p.as_json() for p in manager.plugins])
            return EXIT_OK
        for p in manager.plugins:
            print(f"{p.name} {p.version} ({p.dist})")
            for kind in (*KINDS, "commands"):
                if p.provides.get(kind):
                    print(f"  {kind}: {', '.join(p.provides[kind])}")
        return EXIT_OK
    return run


def build_parser(manager: PluginManager) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lila", description="LILA: language-informed latent actions for assistive teleoperation. "
                                 "Run a session with lila-run; the sub-commands below are the tools around it.",
        epilog="Exit status: 0 success, 2 usage or configuration error, 1 runtime failure, 130 interrupted "
               "(Ctrl-C).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    cli = Commands(sub, manager)
    p = cli.add_command("plugins", help="list installed plugins and what each provides")
    p.add_argument("--json", action="store_true", help="machine-readable list on stdout")
    p.set_defaults(handler=_plugins(manager))
    bench = cli.add_command("bench", help="speed benchmarks (the ones plugins add: loop, gym, train, ...)")
    cli.bench = bench.add_subparsers(dest="bench", metavar="BENCH")

    def bench_usage(args: argparse.Namespace) -> int:
        bench.print_help()
        return EXIT_USAGE

    bench.set_defaults(handler=bench_usage)
    manager.call_commands(cli)
    return parser


def main(argv: list[str] | None = None) -> int:
    manager = load_plugins()
    parser = build_parser(manager)
    args = parser.parse_args(argv)
    setup_logging(getattr(args, "verbose", False), getattr(args, "quiet", False))
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    return guarded(f"lila {args.command}", lambda: handler(args))


if __name__ == "__main__":
    sys.exit(main())
