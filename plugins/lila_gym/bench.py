"""``lila bench gym``: steps per second through the gymnasium environment against the bare loop
(``lila bench loop``'s) on the same robot, scene and controller, in one process, one after the other."""
from __future__ import annotations

import argparse
import time

from lila_core.cli.common import EXIT_OK, print_json


def bench_gym(args: argparse.Namespace) -> int:
    import numpy as np

    from lila_core import clock
    from lila_core.cli.bench import SweepInput
    from lila_core.loop import ControlLoop, LoopOptions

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
