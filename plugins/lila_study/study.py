"""Simulated-user studies: every method × user × task is one episode of the real control loop.

Each episode runs in simulated time with the installed simulated person (the input that declares
``plays_person``), ends when the scene scores the task complete or after ``max_s``, and yields the subtasks
achieved, the time taken and the jerk of the inputs and of the end effector. A language-conditioned method
gets the user's typed request, grounded against the model's bank.
"""
from __future__ import annotations

import hashlib
import json
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lila_core import ConfigError, Controller, Grounding, Scene
from lila_core.loop import ControlLoop, LoopOptions
from lila_core.plugins import Registry
from lila_core.practice import Practice
from lila_core.session import MemoryLog, jsonable
from lila_core.setups import build_section, grounding_for

from .metrics import log_dimensionless_jerk, mean_jerk, wilson_interval
from .operators import simulated_person
from .progress import JobsProgress

if TYPE_CHECKING:
    from concurrent.futures import ProcessPoolExecutor

    from .on_ray import RayExecutor

log = logging.getLogger("lila.study")


@dataclass
class Method:
    label: str
    controller: str
    model: Path | None = None
    #: which of its method's models this is (0: the first; a study with --model-seeds K runs K of each)
    seed: int = 0

    @classmethod
    def parse(cls, text: str) -> Method:
        """``[LABEL:]CONTROLLER[=MODEL_DIR]``."""
        label, sep, rest = text.partition(":")
        if not sep:
            label, rest = "", text
        controller, eq, model = rest.partition("=")
        if not controller:
            raise ConfigError(f"--method {text!r}: expected [LABEL:]CONTROLLER[=MODEL_DIR]")
        return cls(label or controller, controller, Path(model) if eq else None)


@dataclass
class Episode:
    method: str
    user: int
    task: str
    request: str | None
    tries: int  # how many requests the user typed before one grounded to the intended task (0: no language)
    subtasks: dict[str, bool]
    time_s: float
    jerk_input: float
    jerk_ee: float
    accepted: bool | None
    trajectory: np.ndarray = field(repr=False)
    #: the request was refused or grounded to another task (after the user's rephrasings): scored on the intent
    grounding_failure: bool = False
    ldj_ee: float = math.nan  # log dimensionless jerk of the end effector's path
    #: steps whose controller took longer than a period (simulated time: counted, the command kept)
    overruns: int = 0
    #: SHA-256 of the episode's step log: equal for equal episodes, whatever ran before them
    log_hash: str = ""
    #: the simulated person's time on mode presses (reaction times with the stick released)
    mode_switch_s: float = 0.0
    #: the episode's seed: its layout and its person's randomness
    seed: int = 0
    #: which of the method's models ran it (Method.seed; 0 when the method has one)
    model: int = 0
    #: which of the user's trials of this task it was (0 for the first; the paper's protocol has two)
    trial: int = 0
    #: joint positions and gripper closed at every step (states.npz; ``lila inspect --study``)
    q: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=np.float32), repr=False)
    closed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool), repr=False)
    #: the simulated seconds this user practised this method on each task before its episodes
    practice_s_by_task: dict[str, float] = field(default_factory=dict)
    #: this episode's task's place in that practice's order (0: practised first; None: not practised)
    practice_place: int | None = None

    def as_json(self) -> dict:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in vars(self).items() if k not in ("trajectory", "q", "closed")}


@dataclass
class Prepared:
    """A method's controller and (for language-conditioned ones) grounding, built afresh for each episode."""

    method: Method
    controller: Controller
    grounding: Grounding | None


def prepare(registry: Registry, method: Method, scene: str | None = None) -> Prepared:
    """Build a method's controller (and grounding); a learned method without a model gets the scene's bundled
    one (a scene factory's ``models``: controller type -> model folder)."""
    raw = {"type": method.controller}
    bundled = registry.get("scenes", scene).declared(Scene, "models") if scene else {}
    model = method.model if method.model is not None else bundled.get(method.controller)
    if model is not None:
        raw["model"] = str(model)
    section = build_section(registry, f"--method {method.label}", "controllers", raw)
    controller = section.build()
    grounding = grounding_for(registry, section, f"--method {method.label}") if controller.needs_language else None
    return Prepared(method, controller, grounding)


def _type_request(grounding, phrasings: list[str], task: str, rng: np.random.Generator,  # type: ignore[no-untyped-def]
                  max_tries: int = 3) -> tuple[str, int]:
    """Type a request; like a person reading the retrieved exemplar on the console, rephrase when it was
    refused or grounded to another task (up to ``max_tries`` requests)."""
    order = rng.permutation(len(phrasings))
    request = phrasings[int(order[0])]
    for tries, i in enumerate(order[:max_tries], 1):
        request = phrasings[int(i)]
        result = grounding.understand(request)
        if result.accepted and result.task == task:
            return request, tries
    return request, min(max_tries, len(phrasings))


@dataclass(frozen=True)
class Plan:
    """What every episode of a study shares; each worker process builds its own robot, scene and methods."""

    scene: str
    robot: str | None
    methods: tuple[Method, ...]
    users: int
    seed: int
    max_s: float
    user_config: tuple[tuple[str, object], ...] = ()
    tasks: tuple[str, ...] = ()  # empty: all of the scene's
    protocol: str = "every-task"  # one of PROTOCOLS
    #: ``--set robot.KEY=VALUE`` / ``scene.KEY=VALUE``: every world's robot and scene config (sorted items)
    robot_config: tuple[tuple[str, object], ...] = ()
    scene_config: tuple[tuple[str, object], ...] = ()


#: how a study's episodes are chosen, by name: what each user does with each method after practising it
PROTOCOLS = {
    "every-task": "every task once",
    "paper": "2 tasks drawn at random per user (the same for every method), 2 trials each, as the paper's "
             "participants did",
}
#: the paper's protocol: tasks drawn per user, and trials of each
PAPER_TASKS, PAPER_TRIALS = 2, 2


def trials(plan: Plan) -> list[tuple[int, int, int]]:
    """(user, task index in plan.tasks, trial) for every episode one method gets. Under the paper's protocol
    each user's two tasks are drawn from the study's seed and the user alone, so every method meets the same
    person on the same tasks (the paired tests stay paired)."""
    if plan.protocol == "paper":
        out = []
        for user in range(plan.users):
            rng = np.random.default_rng([plan.seed, user, 10**6, 2])  # a stream no task's seed shares
            drawn = rng.choice(len(plan.tasks), size=min(PAPER_TASKS, len(plan.tasks)), replace=False)
            out += [(user, int(t), k) for t in drawn for k in range(PAPER_TRIALS)]
        return out
    return [(user, t, 0) for user in range(plan.users) for t in range(len(plan.tasks))]


_worker: dict = {}


def _start(plan: Plan) -> None:
    from lila_core.cli.common import load_plugins

    _worker.update(registry=load_plugins(report=False).registry, plan=plan)



def _person(registry: Registry, plan: Plan, seed: int):  # type: ignore[no-untyped-def]
    config = {"seed": seed, **dict(plan.user_config)}
    config.setdefault("type", simulated_person(registry))
    return build_section(registry, "input", "inputs", config).build()


def practice(m: int, user: int) -> tuple[dict | None, dict]:
    """(what user ``user`` learned practising method ``m``, where its time went: ``practice_s_by_task`` and
    ``order``). None learned: a user that does not practise. The same person (one seed per user) practises every
    method on the tasks its episodes will ask, each an equal share; a pure function of (method, model, user,
    seed)."""
    w = _worker
    plan, registry = w["plan"], w["registry"]
    seed = int(np.random.default_rng([plan.seed, user, 10**6]).integers(2**31))  # a stream no task's seed shares
    device = _person(registry, plan, seed)
    if not device.practice_s:
        return None, {"practice_s_by_task": {}, "order": []}
    from lila_core.assemble import robot_and_scene
    from lila_core.practice import World

    prepared = prepare(registry, plan.methods[m], plan.scene)  # one controller and grounding for the practice

    def world() -> World:  # built once by practise(), which resets it for every attempt
        robot, scene, _ = robot_and_scene(registry, plan.scene, plan.robot, dict(plan.robot_config),
                                          dict(plan.scene_config))
        assert scene is not None  # a study's plan names its scene (commands._run built it first)
        return World(robot, scene, prepared.controller)

    tasks = list(dict.fromkeys(plan.tasks[t] for u, t, _ in trials(plan) if u == user))
    done = device.practise(world, prepared.grounding, seed, tasks=tasks)
    return device.experience(), {"practice_s_by_task": done.by_task, "order": done.order}


def episode(m: int, user: int, t: int, experience: dict | None = None, trial: int = 0,
            practised: dict | None = None) -> Episode:
    """One episode of method ``m`` with user ``user`` on task ``t`` (in a worker that ``_start`` prepared).

    A pure function of (method, model, user, task, seed): every episode gets a world and a controller of its
    own, built fresh (half a second on the Panda), so nothing an earlier episode did in this process reaches it
    and a study repeats bit for bit whichever worker runs what. The scene's reset noise and the user's own
    randomness depend on (seed, user, task) only, so every method meets the same layouts and the same person;
    the request the user types has a generator of its own. ``practised`` is where the practice's time went
    (``practice()``), recorded with the episode.
    """
    from lila_core.assemble import robot_and_scene

    w = _worker
    plan = w["plan"]
    robot, scene, hz = robot_and_scene(w["registry"], plan.scene, plan.robot, dict(plan.robot_config),
                                       dict(plan.scene_config))
    try:
        done = _episode(w["registry"], plan, prepare(w["registry"], plan.methods[m], plan.scene), robot, scene, hz,
                        user, t, experience, trial)
    finally:
        robot.close()
    if practised:
        order = practised["order"]
        done.practice_s_by_task = dict(practised["practice_s_by_task"])
        done.practice_place = Practice(order=order).place(done.task)
    return done


def episode_seed(study_seed: int, user: int, t: int, trial: int) -> int:
    """An episode's layout and its person's randomness, from the task's place ``t`` among the scene's tasks. A later
    trial of the same task is another layout, and the person's own randomness drawn afresh (what it learned is its
    practice's, as for the first)."""
    return int(np.random.default_rng([study_seed, user, t] + ([3, trial] if trial else [])).integers(2**31))


def _episode(registry: Registry, plan: Plan, prepared: Prepared, robot, scene, hz: float, user: int,  # type: ignore[no-untyped-def]
             t: int, experience: dict | None = None, trial: int = 0) -> Episode:
    method, controller, grounding = prepared.method, prepared.controller, prepared.grounding
    task = (plan.tasks or scene.tasks)[t]
    t = scene.tasks.index(task)  # seeds follow the task, whichever subset runs
    ep_seed = episode_seed(plan.seed, user, t, trial)
    request, tries = None, 0
    if grounding is not None:
        request, tries = _type_request(grounding, scene.requests(task), task,
                                       np.random.default_rng([plan.seed, user, t, 1]))
    device = _person(registry, plan, ep_seed)
    if experience is not None:
        device.recall(experience)
    options = LoopOptions(control_hz=hz, fast=True, duration_s=plan.max_s, seed=ep_seed, task=task,
                          instruction=request, stop_on_complete=True, fixed_task=True)
    memory = MemoryLog()
    loop = ControlLoop(robot, device, controller, options, scene=scene, grounding=grounding, session_log=memory)
    summary = loop.run()
    if summary["ended_by"] == "interrupted":  # Ctrl-C stops the study, never records a cut episode as a failure
        raise KeyboardInterrupt
    steps = [s for s in memory.steps if not s.get("ramp")]  # the episode, not the stop after it
    width = max((len(s["axes"]) for s in steps if s["axes"]), default=1)
    axes = np.array([s["axes"] if s["axes"] and len(s["axes"]) == width else [0.0] * width for s in steps],
                    dtype=float)
    ee = np.array([s["ee"] for s in steps], dtype=float)
    period = 1.0 / hz
    accepted = None if loop.grounded is None else bool(loop.grounded.accepted)
    grounded_task = None if loop.grounded is None else loop.grounded.task
    if loop.grounded is not None and not loop.grounded.accepted:
        log.info("%s user %d: %r was refused", method.label, user, request)
    stats: dict[str, float] = getattr(device, "stats", dict)()  # a simulated person's own counts, if it keeps any
    digest = hashlib.sha256()
    for s in memory.steps:
        digest.update(json.dumps(jsonable(s), sort_keys=True).encode())
    return Episode(method.label, user, task, request, tries,
                   {k: bool(summary["subtasks"].get(k)) if summary["subtasks"] else False for k in scene.subtasks},
                   summary["duration_s"], mean_jerk(axes, period, 2), mean_jerk(ee, period, 3), accepted, ee,
                   grounding_failure=grounding is not None and (not accepted or grounded_task != task),
                   ldj_ee=log_dimensionless_jerk(ee, period), overruns=int(summary.get("overruns", 0)),
                   log_hash=digest.hexdigest(), trial=trial,
                   mode_switch_s=float(stats.get("mode_switch_s", 0.0)), seed=ep_seed,
                   model=method.seed,
                   q=np.array([s["q"] for s in steps], dtype=np.float32),
                   closed=np.array([bool(s["gripper"]) for s in steps], dtype=bool))


def _map(fn, jobs: list[tuple], pool, desc: str, unit: str) -> list:  # type: ignore[no-untyped-def]
    """``fn(*job)`` for every job, in ``pool`` (an executor; None: in this process), with its progress shown
    (progress.JobsProgress); results come back in the jobs' order whatever the workers did."""
    progress = JobsProgress(len(jobs), desc, unit, log)
    results: dict[int, object] = {}

    def done(i: int, result: object) -> None:
        results[i] = result
        progress.update()

    try:
        if pool is None:
            for i, job in enumerate(jobs):
                done(i, fn(*job))
        else:
            from concurrent.futures import as_completed

            futures = {pool.submit(fn, *job): i for i, job in enumerate(jobs)}
            for future in as_completed(futures):
                done(futures[future], future.result())
    finally:
        progress.close()
    return [results[i] for i in range(len(jobs))]


def run_study(plan: Plan, workers: int = 1, executor: str = "pool", address: str | None = None) -> list[Episode]:
    """Each user practises each method (once, whatever the tasks), then every method × user × task is an
    episode, in a pool of ``workers`` processes (or on Ray: ``executor='ray'``, a local instance or the cluster
    at ``address``); episodes come back in a fixed order whatever the workers did."""
    if not plan.tasks:
        raise ValueError("a study plan names its tasks")
    pairs = [(m, u) for m in range(len(plan.methods)) for u in range(plan.users)]
    jobs = [(m, u, t, k) for m in range(len(plan.methods)) for u, t, k in trials(plan)]
    pool: RayExecutor | ProcessPoolExecutor | None = None
    if executor == "ray":
        from .on_ray import RayExecutor

        pool = RayExecutor(plan, workers, address)
    elif workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        pool = ProcessPoolExecutor(workers, initializer=_start, initargs=(plan,))
    else:
        _start(plan)
    try:
        learned = dict(zip(pairs, _map(practice, pairs, pool, "practice", "user")))
        return _map(episode, [(m, u, t, learned[(m, u)][0], k, learned[(m, u)][1]) for m, u, t, k in jobs], pool,
                    "episodes", "ep")
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)  # after Ctrl-C or a failure, queued episodes are not run


def aggregate(episodes: list[Episode], subtasks: tuple[str, ...], methods: tuple[Method, ...] = ()) -> dict:
    """Per method (label), over all of its episodes (all of its models pooled; each model's completion apart)."""
    out: dict[str, dict] = {}
    for label in dict.fromkeys(e.method for e in episodes):
        mine = [e for e in episodes if e.method == label]
        models = {m.seed: m.model for m in methods if m.label == label}
        done = [e.time_s for e in mine if e.subtasks.get("complete")]
        out[label] = {
            "subtasks": {s: float(np.mean([e.subtasks[s] for e in mine])) for s in subtasks},
            # every episode counts: a failure at the time limit (it ran to it), so methods are compared on the
            # same episodes; the mean over a method's own successes alone is kept apart, labelled as such
            "time_s": float(np.mean([e.time_s for e in mine])),
            "time_s_median_per_task": {t: float(np.median([e.time_s for e in mine if e.task == t]))
                                       for t in dict.fromkeys(e.task for e in mine)},
            "time_s_completed_only": float(np.mean(done)) if done else None,
            "jerk_input": float(np.mean([e.jerk_input for e in mine])),
            "jerk_ee": float(np.mean([e.jerk_ee for e in mine])),
            "episodes": len(mine),
            "requests_per_episode": float(np.mean([e.tries for e in mine])),
            "grounding_failures": int(sum(e.grounding_failure for e in mine)),
            # steps whose controller took longer than a period, counted (never a changed command)
            "overruns": int(sum(e.overruns for e in mine)),
            # beside the published figure for a 2-axis joystick on an assistive arm: ~17 % (Herlant et al. 2016)
            "mode_switch_share": float(sum(e.mode_switch_s for e in mine) / max(1e-9, sum(e.time_s for e in mine))),
            "ldj_ee": float(np.nanmean([e.ldj_ee for e in mine])) if any(math.isfinite(e.ldj_ee) for e in mine)
            else None,
            "per_task": {t: float(np.mean([e.subtasks.get("complete", False) for e in mine if e.task == t]))
                         for t in dict.fromkeys(e.task for e in mine)},
            "complete_ci95": wilson_interval(sum(bool(e.subtasks.get("complete")) for e in mine), len(mine)),
            # where each user's practice of this method went, and completion by the task's place in its order
            # keyed by user ("USER:MODEL" where the method has several models: each model is practised apart)
            "practice_s_by_task": {(f"{u}:{k}" if len({e.model for e in mine}) > 1 else str(u)): e.practice_s_by_task
                                   for (u, k), e in {(e.user, e.model): e for e in mine}.items()
                                   if e.practice_s_by_task},
            "complete_by_practice_place": {
                str(p): float(np.mean([bool(e.subtasks.get("complete")) for e in mine if e.practice_place == p]))
                for p in sorted({e.practice_place for e in mine if e.practice_place is not None})},
            # several models of the method (--model-seeds): each one's completion, beside the pooled figures above
            "per_model": {str(k): {"model": str(models[k]) if models.get(k) else "bundled",
                                   "complete": float(np.mean([bool(e.subtasks.get("complete")) for e in mine
                                                              if e.model == k])),
                                   "complete_ci95": wilson_interval(
                                       sum(bool(e.subtasks.get("complete")) for e in mine if e.model == k),
                                       sum(e.model == k for e in mine))}
                          for k in sorted({e.model for e in mine})} if len({e.model for e in mine}) > 1 else {},
            "per_task_ci95": {t: wilson_interval(sum(bool(e.subtasks.get("complete")) for e in mine if e.task == t),
                                                 sum(e.task == t for e in mine))
                              for t in dict.fromkeys(e.task for e in mine)},
        }
    return {"methods": out}
