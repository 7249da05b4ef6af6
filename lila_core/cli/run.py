"""``lila-run``: one teleoperation session from a setup, command-line overrides, or the embedded default."""
from __future__ import annotations

import argparse
import logging
import sys
from typing import Any

from .. import setups
from ..defaults import default_setup
from ..runner import run_session
from .common import EXIT_INTERRUPTED, EXIT_OK, guarded, load_plugins, print_json, setup_logging

log = logging.getLogger("lila.run")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="lila-run",
        description="Run a teleoperation session. With no arguments, runs the embedded default: the Panda at the "
                    "breakfast buffet, a simulated person typing 'put the banana in the basket' and driving the "
                    "bundled LILA model, headless, in real time. `lila-run --robot panda-bullet --input joystick` "
                    "is your own session: type an instruction, move the stick; add --ui web to see the arm and stop it "
                    "from a browser. Setups are YAML (see "
                    "docs/setups.md); every field can be overridden with --set.",
        epilog="Exit status: 0 the session ran to its end (a bound, completion, or the end of its input), 2 "
               "configuration or usage error, 1 runtime failure (a device that cannot be opened, before anything is "
               "written; or a failure mid-session, the arm ramped to rest and the session folder kept), 130 "
               "interrupted by Ctrl-C (the arm ramped to rest, the session folder kept).")
    p.add_argument("--config", metavar="FILE", help="setup YAML (may 'extends' others)")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], dest="sets",
                   help="override a field, e.g. --set robot.control_hz=30 (repeatable; values read as YAML)")
    own = ("; without --config, --robot, --input or --controller starts a person's own session from the robot's preset "
           "instead of the embedded default (give the input too), where --set keeps the default")
    p.add_argument("--robot", metavar="R", help="shorthand for --set robot.type=R" + own)
    p.add_argument("--input", metavar="I", help="shorthand for --set input.type=I" + own)
    p.add_argument("--controller", metavar="C", help="shorthand for --set controller.type=C" + own)
    p.add_argument("--model", metavar="DIR", help="shorthand for --set controller.model=DIR")
    p.add_argument("--ui", metavar="D", help="shorthand for --set ui.type=D: how the session is shown, e.g. "
                                             "'web' (the operator's page in a browser), 'terminal' or 'none' (the "
                                             "terminal's status line only; --input keyboard on a robot with no "
                                             "window of its own opens the page unless --ui none)")
    p.add_argument("--instruction", metavar="TEXT", help="the first instruction, e.g. 'put the banana in the basket'")
    bound = p.add_mutually_exclusive_group()
    bound.add_argument("--steps", type=int, metavar="N", help="stop after N control steps")
    bound.add_argument("--duration", type=float, metavar="S", help="stop after S seconds of session time")
    p.add_argument("--headless", action="store_true", help="no GUI window (shorthand for robot.headless=true)")
    p.add_argument("--fast", action="store_true", help="simulated time, as fast as the machine allows")
    p.add_argument("--seed", type=int, help="seed for the scene and reset noise")
    p.add_argument("--log", metavar="DIR", help="session folder (default runs/session-<time>)")
    p.add_argument("--json", action="store_true", help="print the session summary as JSON on stdout")
    p.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors on stderr")
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    return p


def overrides(args: argparse.Namespace) -> list[tuple[list[str], object]]:
    """Command-line flags as (path, value) overrides; --set comes last so it wins."""
    out: list[tuple[list[str], object]] = []
    for flag, path in (("robot", "robot.type"), ("input", "input.type"), ("controller", "controller.type"),
                       ("ui", "ui.type"), ("model", "controller.model"), ("instruction", "session.instruction"),
                       ("steps", "session.steps"), ("duration", "session.duration_s"), ("seed", "session.seed"),
                       ("log", "log.dir")):
        value = getattr(args, flag)
        if value is not None:
            out.append((path.split("."), value))
    if args.headless:
        out.append((["robot", "headless"], True))
    if args.fast:
        out.append((["session", "fast"], True))
    if args.steps is not None or args.duration is not None:
        # an explicit bound replaces the other one a setup may carry
        other = "duration_s" if args.steps is not None else "steps"
        out.append((["session", other], None))
    out.extend(setups.parse_override(s) for s in args.sets)
    return out


def _outcome(summary: dict[str, Any]) -> str:
    """Whether the session's task was done, for its last line ("" without a task)."""
    if not summary.get("task"):
        return ""
    done = summary.get("subtasks") or {}
    if done.get("complete"):
        return f"task {summary['task']}: complete; "
    achieved = ", ".join(k for k, v in done.items() if v) or "nothing"
    return f"task {summary['task']}: not complete ({achieved} done); "


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    setup_logging(args.verbose, args.quiet)

    def body() -> int:
        manager = load_plugins()
        if args.config:
            data = setups.load_file(args.config)
        else:
            data = default_setup()
            if args.robot or args.input or args.controller:
                # a person's own session: the default's simulated person, bounds and headless window stay out
                data = {"robot": {"type": data["robot"]["type"]}}
        data = setups.apply_overrides(data, overrides(args))
        setup = setups.build(data, manager.registry)
        summary, folder = run_session(setup)
        log.info("%s%d steps in %.1f s (%s); session folder %s", _outcome(summary), summary["steps"],
                 summary["duration_s"], summary["ended_by"], folder)
        if args.json:
            print_json({**summary, "session_dir": str(folder)})
        # an interrupted session is not a success: shells expect 128 + SIGINT
        return EXIT_INTERRUPTED if summary["ended_by"] == "interrupted" else EXIT_OK

    return guarded("lila-run", body)


if __name__ == "__main__":
    sys.exit(main())
