"""``lila study``: simulated-user studies that reproduce the paper's experiments."""
from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from pathlib import Path

from lila_core import ConfigError, Scene
from lila_core.assemble import robot_and_scene, world_settings
from lila_core.cli.common import EXIT_OK, load_plugins, print_json, scene_tasks
from lila_core.setups import build_section, parse_override

from .operators import simulated_person
from .resume import plan_json, read_back, settings
from .study import PROTOCOLS, Method, Plan, aggregate, prepare, run_study, trials

log = logging.getLogger("lila.study")

STUDY_EVERY_S = 1.0  # the report's control-space measurement: one state per second of each episode


def study(args: argparse.Namespace) -> int:
    registry = load_plugins(report=False).registry
    methods = [Method.parse(m) for m in args.method]
    if not methods:
        raise ConfigError("--method: give at least one, e.g. --method lila-1:lila=models/lila-1d")
    methods = _models_per_method(registry, methods, args)
    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers: must be ≥ 1")
    if args.resume and not args.out:
        raise ConfigError("--resume: only with --out (the folder to read finished studies back from)")
    if args.address and args.executor != "ray":
        raise ConfigError("--address: only with --executor ray")
    user: dict = {}
    for kv in args.user:
        path, value = parse_override(kv)
        user[".".join(path)] = value
    operator = simulated_person(registry, user.get("type"))  # the operators' input, by its declared role
    persons = [p.strip() for p in args.persons.split(",") if p.strip()] if args.persons else []
    if persons and "preset" in user:
        raise ConfigError("--persons and --user preset=…: give the operators one way")
    if len(set(persons)) != len(persons):
        raise ConfigError(f"--persons: each operator once ({args.persons})")
    for person in persons or [None]:  # a bad field or operator fails here, before any episode
        build_section(registry, "--user", "inputs", {**user, "type": operator,
                                                     **({"preset": person} if person else {})})
    if len(persons) <= 1:
        result, timing, _ = _run(registry, methods, args, {**user, **({"preset": persons[0]} if persons else {})},
                                 Path(args.out) if args.out else None, resume=args.resume)
        if args.json:
            print_json({**result, "timing": timing})
        else:
            _print(result)
        return EXIT_OK
    from . import verdicts

    runs: dict[str, tuple[dict, dict, list]] = {}  # (results, timing, episodes) under each operator
    for person in persons:
        log.info("the study under %s (%d of %d)", person, len(runs) + 1, len(persons))
        runs[person] = _run(registry, methods, args, {**user, "preset": person},
                            Path(args.out) / person if args.out else None, resume=args.resume)
    labels = list(dict.fromkeys(m.label for m in methods))
    rows = verdicts.rows({p: episodes for p, (_, _, episodes) in runs.items()}, labels)
    combined = {"persons": {p: result for p, (result, _, _) in runs.items()}, "verdicts": rows}
    if args.out:
        out = Path(args.out)
        (out / "verdicts.json").write_text(json.dumps(rows, indent=2) + "\n")
        (out / "report.md").write_text(verdicts.markdown(rows, persons, "lila " + " ".join(sys.argv[1:])))
        log.info("verdicts across %s in %s", ", ".join(persons), out / "report.md")
    if args.json:
        print_json(combined)
    else:
        for result, _, _ in runs.values():
            _print(result)
        for v in rows:
            print(f"{v['reference']} vs {v['against']}, {v['measure']}: "
                  f"{'robust' if v['robust'] else 'not robust'} across {', '.join(persons)}")
    return EXIT_OK


def _print(result: dict) -> None:
    print(f"operator: {result['operator']}")
    for label, r in result["methods"].items():
        rates = ", ".join(f"{k} {v:.0%}" for k, v in r["subtasks"].items())
        failed = r["subtasks"].get("complete", 1.0) < 1.0  # a failure's time is the episode's limit
        time_s = f"{r['time_s']:.1f} s{' (failures at the limit)' if failed else ''}"
        print(f"{label}: {rates}; time {time_s}; jerk input {r['jerk_input']:.2f}, ee {r['jerk_ee']:.2f} "
              f"({r['episodes']} episode{'' if r['episodes'] == 1 else 's'})")


def _operator(preset: str) -> str:
    return ("oracle: the privileged planner, a ceiling on what each control space allows, not a person"
            if preset == "oracle" else f"the simulated person ({preset}), practised on each method before its episodes")


def _run(registry, methods: list[Method], args: argparse.Namespace, user: dict,  # type: ignore[no-untyped-def]
         out: Path | None, resume: bool = False) -> tuple[dict, dict, list]:
    """One study under one operator: (results, timing, episodes); with ``out`` its files and report there (with
    ``resume``, read back from there when they hold this study already)."""
    started = time.perf_counter()
    worlds = world_settings(args.set)  # a bad field fails here, building the first world
    robot, scene, hz = robot_and_scene(registry, args.scene, args.robot, worlds["robot"], worlds["scene"])
    try:
        if scene is None:  # no scene named (an empty --scene)
            raise ConfigError("--scene: required")
        # the pictures and the control-space section show each method's first model (its others: `lila inspect`)
        prepared = [prepare(registry, m, args.scene) for m in methods if m.seed == 0]
        tasks = scene_tasks(scene, args.tasks)
        plan = Plan(args.scene, args.robot, tuple(methods), args.users, args.seed, args.max_seconds,
                    tuple(sorted(user.items())), tasks, args.protocol, tuple(sorted(worlds["robot"].items())),
                    tuple(sorted(worlds["scene"].items())))
        preset = str(user.get("preset", "practised"))
        if resume and out is not None and (done := read_back(out, plan, scene.tasks, _operator(preset))) is not None:
            return done
        workers = args.workers or min(os.cpu_count() or 1, len(methods) * len(trials(plan)))
        episodes = run_study(plan, workers, args.executor, args.address)
        result = aggregate(episodes, scene.subtasks, plan.methods)
        result["protocol"] = {"name": args.protocol, "what": PROTOCOLS[args.protocol]}
        result["operator"] = _operator(preset)
        if (worlds_set := settings(plan)) is not None:  # the worlds were not the defaults: the report says how
            result["settings"] = worlds_set
        # how often a controller overran its period depends on the machine's load, never on a command: it goes to
        # timing.json, so that results.json and episodes.jsonl are the same for the same study on any machine
        timing = {"overruns": {label: r.pop("overruns") for label, r in result["methods"].items()},
                  "episode_overruns": [e.overruns for e in episodes], "workers": workers,
                  "practice_and_episodes_s": round(time.perf_counter() - started, 1)}
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            (out / "plan.json").unlink(missing_ok=True)  # a folder being rewritten holds no finished study
            _write(out, args, result, timing, episodes, robot, scene, hz, prepared, tasks)
            # the wall time a user waits; timing.json again (_write wrote it before the report, which can fail)
            timing["with_report_s"] = round(time.perf_counter() - started, 1)
            (out / "timing.json").write_text(json.dumps(timing, indent=2) + "\n")
            # last: what --resume compares, and the mark of a finished study
            (out / "plan.json").write_text(json.dumps(plan_json(plan), indent=2) + "\n")
    finally:
        robot.close()
    return result, timing, episodes


def _write(out: Path, args: argparse.Namespace, result: dict, timing: dict, episodes: list, robot, scene,  # type: ignore[no-untyped-def]
           hz: float, prepared: list, tasks: tuple[str, ...]) -> None:
    """A study folder: results, timing, episodes, states, pictures and the report (with ``--inspect`` each
    latent-action model's control space at the expert's and the study's states)."""
    (out / "results.json").write_text(json.dumps(result, indent=2) + "\n")
    (out / "timing.json").write_text(json.dumps(timing, indent=2) + "\n")
    (out / "episodes.jsonl").write_text("".join(json.dumps({k: v for k, v in e.as_json().items()
                                                            if k != "overruns"}) + "\n" for e in episodes))
    from . import inspection, plots, report

    robot.reset(args.seed)
    scene.reset(args.seed)  # the episodes ran in the workers: lay the table here for the pictures
    plots.trajectories(out / "trajectories.png", episodes, scene)
    panels = [(p.method.label, p.controller,
               {t: p.grounding.understand(scene.requests(t)[0]) for t in scene.tasks} if p.grounding else {})
              for p in prepared]
    plots.control_space(out / "control-space.png", robot, scene, panels, hz, tasks)
    inspection.save_states(out / "states.npz", episodes)
    inspected = {}
    for p in prepared if args.inspect else []:  # each latent-action model's control space
        if getattr(getattr(p.controller, "model", None), "latent_dim", 0) >= 1 and inspection.has_expert(scene):
            paths = [(e.task, e.seed, list(zip(e.q.astype(float), e.closed))) for e in episodes
                     if e.method == p.method.label]
            inspected[p.method.label] = inspection.inspect(robot, scene, p.controller, p.grounding, tasks,
                                                           hz, study=paths, every_s=STUDY_EVERY_S)
            (out / f"inspect-{p.method.label}.json").write_text(
                json.dumps(inspected[p.method.label], indent=2) + "\n")
            inspection.picture(out / f"inspect-{p.method.label}.png", inspected[p.method.label],
                               f"control space of {p.method.label} (lila inspect)")
    md, page = report.write(out, result, episodes, scene.subtasks, "lila " + " ".join(sys.argv[1:]),
                            sum(timing["overruns"].values()), inspected)
    (out / "results.json").write_text(json.dumps(result, indent=2) + "\n")  # with the Wilcoxon tests
    log.info("results, episodes, %s, %s and pictures in %s", md.name, page.name, out)


def _models_per_method(registry, methods: list[Method], args: argparse.Namespace) -> list[Method]:  # type: ignore[no-untyped-def]
    """Number each method's models: a label given again (the same controller, another model folder) is another
    model of that method; ``--model-seeds K`` adds, to each learned method given without a model, the models
    seed-1 .. seed-(K-1) from ``--models-dir`` (``make model-seeds SEEDS=K``) beside the bundled one."""
    if args.model_seeds < 1:
        raise ConfigError("--model-seeds: must be ≥ 1")
    bundled = registry.get("scenes", args.scene).declared(Scene, "models") if registry.find(
        "scenes", args.scene) else {}
    out: list[Method] = []
    for m in methods:
        if args.model_seeds > 1 and m.model is None and m.controller in bundled:
            for k in range(1, args.model_seeds):
                folder = Path(args.models_dir) / f"seed-{k}" / m.controller
                if not (folder / "model.json").is_file():
                    raise ConfigError(f"--model-seeds {args.model_seeds}: no model {folder}; train them with "
                                      f"`make model-seeds SEEDS={args.model_seeds}` (or give --models-dir)")
            out += [Method(m.label, m.controller, None, 0)]
            out += [Method(m.label, m.controller, Path(args.models_dir) / f"seed-{k}" / m.controller, k)
                    for k in range(1, args.model_seeds)]
            continue
        same = [o for o in out if o.label == m.label]
        if same and same[0].controller != m.controller:
            raise ConfigError(f"--method {m.label}: given for {same[0].controller} and {m.controller}; labels of "
                              "different methods must differ (LABEL:CONTROLLER=MODEL)")
        if same and (m.model == same[0].model or m.model is None):
            raise ConfigError(f"--method {m.label}: given twice with the same model; another model of a method "
                              "is the same label with another MODEL_DIR")
        out.append(Method(m.label, m.controller, m.model, len(same)))
    return out


def add(cli) -> None:  # type: ignore[no-untyped-def]
    p = cli.add_command("study", help="simulated-user study comparing control methods on a scene",
                        description="Runs every method with N simulated users on the scene's tasks (every "
                                    "task once, or the paper's protocol: --protocol paper), in the real loop in "
                                    "simulated time, and reports subtask success rates, time and jerk. With --out "
                                    "also writes episodes, trajectories and control spaces.")
    p.add_argument("--scene", required=True, help="the scene whose tasks are studied (e.g. breakfast, cross)")
    p.add_argument("--robot", help="robot (default: the scene's own)")
    p.add_argument("--method", action="append", default=[], metavar="[LABEL:]CONTROLLER[=MODEL_DIR]",
                   help="a method to compare (repeatable; the same label again with another MODEL_DIR is another "
                        "model of that method)")
    p.add_argument("--model-seeds", type=int, default=1, metavar="K",
                   help="run every user on K trained models of each learned method given without a model: the "
                        "bundled one and seed-1 .. seed-(K-1) from --models-dir (train them with `make "
                        "model-seeds SEEDS=K`); the report pools them and gives each one's completion")
    p.add_argument("--models-dir", default="build/model-seeds", metavar="DIR",
                   help="where --model-seeds finds seed-k/CONTROLLER (default build/model-seeds)")
    p.add_argument("--users", type=int, default=10, help="simulated users per method (default 10, as the paper's "
                                                        "participants)")
    p.add_argument("--tasks", default="all", help="all, or a comma-separated list of the scene's tasks")
    p.add_argument("--protocol", choices=tuple(PROTOCOLS), default="every-task",
                   help="what each user does with each method after practising it: " +
                        "; ".join(f"{k}: {v}" for k, v in PROTOCOLS.items()) + " (default every-task)")
    p.add_argument("--persons", metavar="A,B,…", help="run the study under each of these operators (presets: "
                   "practised, novice, oracle: a ceiling, not a person), each in OUT/NAME, and write the verdicts "
                   "across them (OUT/report.md, verdicts.json): a comparison is robust only where it holds under "
                   "all of them and for every model seed")
    p.add_argument("--resume", action="store_true",
                   help="with --out: read back a study (with --persons: each operator's, OUT/NAME) that the "
                        "folder already holds finished, and run only the rest (an interrupted study goes on where "
                        "it stopped); another study there is an error, never mixed in")
    p.add_argument("--inspect", action="store_true",
                   help="with --out: also measure each latent-action model's control space at the expert's and "
                        "the study's states (lila inspect; minutes on one core); later: lila inspect MODEL --study OUT")
    p.add_argument("--user", action="append", default=[], metavar="KEY=VALUE",
                   help="a field of the simulated user, for every method alike (e.g. preset=novice, judge=linear)")
    p.add_argument("--set", action="append", default=[], metavar="scene.KEY=VALUE",
                   help="the config of every world's scene or robot, for every method alike (repeatable; e.g. "
                        "scene.randomize=0: every object at its usual place; robot.dispatch_jitter_s=0.02)")
    p.add_argument("--seed", type=int, default=0, help="the study's seed: layouts and users follow it (default 0)")
    p.add_argument("--max-seconds", type=float, default=60.0,
                   help="longest episode (simulated time; default 60 s: a minute of a person's patience)")
    p.add_argument("--workers", type=int, help="episodes run in this many processes (default: one per core)")
    p.add_argument("--executor", choices=("pool", "ray"), default="pool",
                   help="where episodes run: a local process pool (default), or Ray (pip install 'lila[ray]'), "
                        "for studies of hundreds of simulated people; the results are the same")
    p.add_argument("--address", metavar="ADDR", help="with --executor ray: the Ray cluster to join (default: "
                                                     "start a local instance with --workers CPUs)")
    p.add_argument("--out", metavar="DIR", help="write results.json, episodes.jsonl and pictures here (default: "
                                                "nothing written, the results printed)")
    p.add_argument("--json", action="store_true", help="print the results as JSON on stdout (progress stays on stderr)")
    p.set_defaults(handler=study)
