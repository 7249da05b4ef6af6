"""``lila bench loop`` and ``lila bench gym``: the control loop's speed, headless in simulated time, on a
deterministic input sweep, and the gymnasium environment's steps per second against the bare loop's on the same
robot, scene and controller, in one process, one after the other. Numbers, never timed tests."""
from __future__ import annotations

import argparse
import math
import sys
import time

from lila_core import InputDevice, InputFrame, clock
from lila_core.assemble import robot_and_scene
from lila_core.cli.common import EXIT_OK, load_plugins, print_json
from lila_core.loop import ControlLoop, LoopOptions
from lila_core.setups import build_section, grounding_for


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


def bench_gym(args: argparse.Namespace) -> int:
    import numpy as np

    from .env import LilaEnv

    env = LilaEnv(robot=args.robot, scene=args.scene, task=args.task, control=args.control,
                  max_seconds=1e6)  # never truncated within the bench
    try:
        env.reset(seed=0)
        assert env.loop is not None  # reset() began a session (and each reset after begins the next)
        action = np.zeros(env.action_space.shape, dtype=np.float32)
        action[env.axes] = -1.0  # the gripper open, as the loop's sweep leaves it
        t0 = time.perf_counter()
        sweep = SweepInput()  # lila bench loop's input, read on the environment's session clock
        for _ in range(args.steps):
            with clock.use(env.loop.clock):
                axes = sweep.read().axes
            action[:2] = axes[: min(2, env.axes)]
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        env_hz = args.steps / (time.perf_counter() - t0)
        loop = env.loop
        options = LoopOptions(control_hz=env.control_hz, fast=True, steps=args.steps, seed=0, task=loop.task,
                              instruction=loop.instruction, safety=env.setup.safety)
        env.end_episode()
        summary = ControlLoop(env.robot, SweepInput(), env.controller, options, scene=env.scene,
                              grounding=env.grounding).run()
    finally:
        env.close()
    result = {"env_steps_per_s": env_hz, "loop_hz": summary["loop_hz_mean"], "ratio": env_hz / summary["loop_hz_mean"],
              "steps": args.steps, "robot": args.robot, "scene": args.scene, "control": args.control}
    if args.json:
        print_json(result)
    else:
        print(f"{args.robot} + {args.scene} + {args.control}: environment {env_hz:.0f} steps/s, loop "
              f"{result['loop_hz']:.0f} steps/s ({result['ratio']:.2f}x)")
    return EXIT_OK


def add(cli) -> None:  # type: ignore[no-untyped-def]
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
    b = cli.add_bench("gym", help="the gymnasium environment's steps/s against the bare loop's",
                      description="Steps the gymnasium environment on the loop bench's input sweep, then runs the "
                                  "bare loop (as `lila bench loop`) on the same robot, scene and controller, and "
                                  "reports both rates and their ratio.")
    b.add_argument("--robot", default="panda-bullet")
    b.add_argument("--scene", default="breakfast")
    b.add_argument("--task", default=None, help="the episode's task (default: the scene's first)")
    b.add_argument("--control", default="lila", help="any controller, or joints (default lila)")
    b.add_argument("--steps", type=int, default=2000)
    b.add_argument("--json", action="store_true")
    b.set_defaults(handler=bench_gym)
