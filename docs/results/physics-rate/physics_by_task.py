"""A work script (not a command of the project): PyBullet's physics time per control step, task by task, along one
scripted demonstration each (the expert driving, style ``lila``, seed 0), with ``stepSimulation`` timed.

    .venv/bin/python docs/results/physics-rate/physics_by_task.py [physics_hz=HZ] [marbles=N] [iters=N] [dop=0|1]

(the project's environment, from the repository's root).

Each argument overrides a default (240 Hz, 10 marbles, 20 solver iterations, deterministic overlapping pairs on);
``iters`` and ``dop`` are set on PyBullet after the robot is built.
"""
import sys
import time

import numpy as np
from lila_data.demos import record

from lila_core.assemble import robot_and_scene
from lila_core.cli.common import load_plugins

TASKS = ["pick-banana", "pick-fruit-basket", "pick-cereal", "pour-cereal", "pour-coffee"]

KEYS = ("physics_hz", "marbles", "iters", "dop")
if any(a in ("-h", "--help") for a in sys.argv[1:]):
    print(__doc__)
    sys.exit(0)
try:
    args = {k: float(v) for k, v in (a.split("=", 1) for a in sys.argv[1:])}
except ValueError:
    sys.exit(f"give KEY=NUMBER arguments, KEY one of {', '.join(KEYS)} (--help)")
if set(args) - set(KEYS):
    sys.exit(f"unknown {', '.join(sorted(set(args) - set(KEYS)))}: give one of {', '.join(KEYS)} (--help)")
robot_cfg = {"physics_hz": args["physics_hz"]} if "physics_hz" in args else {}
scene_cfg = {"marbles": int(args["marbles"])} if "marbles" in args else {}
robot, scene, hz = robot_and_scene(load_plugins(report=False).registry, "breakfast", "panda-bullet", robot_cfg,
                                   scene_cfg)
if "iters" in args:
    robot.sim.setPhysicsEngineParameter(numSolverIterations=int(args["iters"]))
if "dop" in args:
    robot.sim.setPhysicsEngineParameter(deterministicOverlappingPairs=int(args["dop"]))
times: list[float] = []
step = robot._step_sim


def timed() -> None:
    t0 = time.perf_counter()
    step()
    times.append(time.perf_counter() - t0)


robot._step_sim = timed
for task in TASKS:
    times.clear()
    rec = record(robot, scene, task, "lila", 0, hz, ["a demonstration"], 60.0)
    per_step = np.add.reduceat(np.array(times), np.arange(0, len(times), robot.period_steps)) * 1e3
    print(f"{task:18s} {len(rec.commands):4d} steps, complete {rec.completed}: physics {per_step.mean():.2f} ms "
          "per control step")
