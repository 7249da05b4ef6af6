"""``lila bench``: speed benchmarks, reported as numbers (never timed tests)."""
from __future__ import annotations

import argparse
import math
import sys
from typing import TYPE_CHECKING

from .. import clock
from ..assemble import robot_and_scene
from ..inputs import InputDevice, InputFrame
from ..loop import ControlLoop, LoopOptions
from ..setups import build_section, grounding_for
from .common import EXIT_OK, load_plugins, print_json

if TYPE_CHECKING:
    from .main import Commands


class SweepInput(InputDevice):
    """A deterministic two-axis sweep (incommensurate sines), so every benchmark run sees the same input."""

    def read(self) -> InputFrame:
        t = clock.now()
        return InputFrame(axes=(math.sin(2 * math.pi * 0.4 * t), math.cos(2 * math.pi * 0.23 * t)))


def bench_loop(args: argparse.Namespace) -> int:
    registry = load_plugins(report=False).registry
    robot, scene, control_hz = robot_and_scene(registry, args.scene, args.robot)
    try:
        controller_raw = {"type": args.controller, **({"model": args.model} if args.model else {})}
        section = build_section(registry, "controller", "controllers", controller_raw)
        controller = section.build()
        grounding = grounding_for(registry, section, "--instruction") if args.instruction else None
        if controller.needs_language and grounding is None:
            print(f"lila bench loop: {args.controller!r} needs an instruction; without --instruction every step "
                  "is the zero command, not a decode", file=sys.stderr)
        options = LoopOptions(control_hz=control_hz, fast=True, steps=args.steps, instruction=args.instruction)
        summary = ControlLoop(robot, SweepInput(), controller, options, scene=scene, grounding=grounding).run()
    finally:
        robot.close()
    result = {k: summary[k] for k in ("controller_p50_ms", "controller_p99_ms", "safety_p99_ms", "realtime_factor")}
    result = {"loop_hz": summary["loop_hz_mean"], **result, "steps": summary["steps"], "robot": args.robot,
              "controller": args.controller}
    if args.json:
        print_json(result)
    else:
        print(f"{args.robot} + {args.controller}: {result['loop_hz']:.0f} steps/s, "
              f"{result['realtime_factor']:.1f}x real time, controller p50 {result['controller_p50_ms']:.3f} ms "
              f"p99 {result['controller_p99_ms']:.3f} ms, safety p99 {result['safety_p99_ms']:.3f} ms")
    return EXIT_OK


def add(cli: Commands) -> None:
    p = cli.add_command("bench", help="speed benchmarks (loop, and those plugins add)")
    cli.bench = p.add_subparsers(dest="bench", metavar="BENCH")
    loop = cli.add_bench("loop", help="the control loop, headless, in simulated time",
                         description="Runs the loop headless in fast mode on a deterministic input sweep and "
                                     "reports steps/s, real-time factor and controller/safety latencies.")
    loop.add_argument("--robot", default="cross2d")
    loop.add_argument("--scene", default=None, help="attach a scene (its scoring is then part of each step)")
    loop.add_argument("--controller", default="direct")
    loop.add_argument("--model", default=None, help="model folder for learned controllers")
    loop.add_argument("--instruction", metavar="TEXT", help="ground this first, for a language-conditioned "
                                                             "controller (e.g. lila): its steps then decode")
    loop.add_argument("--steps", type=int, default=20000)
    loop.add_argument("--json", action="store_true")
    loop.set_defaults(handler=bench_loop)

    def usage(args: argparse.Namespace) -> int:
        p.print_help()
        return 2

    p.set_defaults(handler=usage)
