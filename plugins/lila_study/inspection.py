"""``lila inspect``: a model's control space measured along a scene's tasks (see :mod:`.controlspace`).

States come from the scene's scripted expert on held-out layouts (the path a task needs, followed kinematically
through the safety filter), or from recorded demonstrations (``lila demos``), and, given a study folder, from the
states its operator reached with the method (``states.npz``, written by ``lila study --out``): where a person
actually takes the arm.
"""
from __future__ import annotations

import json
import logging
import math
import zipfile
from pathlib import Path

import numpy as np

from lila_core import ConfigError, InputFrame, LilaError, RobotState, Scene
from lila_core.datasets import Dataset
from lila_core.safety import SafetyConfig, SafetyFilter

from . import geometry
from .controlspace import HORIZON_S, WEIGHTS, Measured, Progress, inputs, measure, needed, phases, summarise
from .progress import JobsProgress

log = logging.getLogger("lila.study")

EVERY_S = 0.5  # one state measured per half second of an episode
EXPERT_MAX_S = 60.0
WHERE = {"expert": "the scripted expert's path (held-out layouts)", "demos": "the recorded demonstrations",
         "study": "the study's states"}
PHASES = ["approach", "align", "lift", "carry", "place", "tilt", "untilt", "away"]  # the order they come in
LAYOUT_SEED = 7_000_000  # held-out layouts: the bundled demonstrations are seeded from 0


def has_expert(scene) -> bool:  # type: ignore[no-untyped-def]
    """Whether a scene brings a scripted expert (whose path the control space is measured along)."""
    return scene is not None and type(scene).expert is not Scene.expert


def expert_path(robot, scene, task: str, seed: int, hz: float) -> list[tuple[np.ndarray, bool]]:  # type: ignore[no-untyped-def]
    """The scene's scripted expert (pure forward style) on the layout of ``seed``, its commands through the
    core's safety filter as in a recorded demonstration and integrated without physics: (joint positions,
    gripper closed) at every control step."""
    state = robot.reset(seed)
    scene.reset(seed)
    scene.arrange(task)
    wide = state.gripper  # the gripper's opening at reset: a state's gripper is its width, 0 when closed
    expert = scene.expert(robot, task, "il", np.random.default_rng(seed))
    limits, dt = robot.limits(), 1.0 / hz
    clock = [0.0]
    safety = SafetyFilter(SafetyConfig(), limits, dt, lambda: clock[0])
    q, closed = np.asarray(state.q, dtype=float).copy(), False
    path = [(q.copy(), closed)]
    for _ in range(int(EXPERT_MAX_S * hz)):
        seen = RobotState(q=q, dq=np.zeros_like(q), ee_pose=robot.forward(q), gripper=0.0 if closed else wide,
                          t=clock[0])
        cmd = expert.act(seen)
        if cmd is None:
            break
        safety.note_input(InputFrame(axes=()))
        safe = safety.filter(cmd, seen).command
        q = np.clip(q + np.asarray(safe.joint_velocity, dtype=float) * dt, limits.q_min, limits.q_max)
        closed = bool(safe.gripper) if safe.gripper is not None else closed
        clock[0] += dt
        path.append((q.copy(), closed))
    return path


def measure_path(robot, scene, controller, grounded, task: str, seed: int,  # type: ignore[no-untyped-def]
                 path: list[tuple[np.ndarray, bool]], hz: float, every_s: float = EVERY_S) -> list[Measured]:
    """The control space at one state per ``every_s`` of a path, each against the waypoint it heads for (the
    scene's waypoints on the layout of ``seed``)."""
    wide = robot.reset(seed).gripper
    scene.reset(seed)
    scene.arrange(task)
    goals = scene.subgoals(task)
    names = phases(goals)
    progress = Progress(goals)
    limits = robot.limits()
    held = inputs(max(1, controller.input_axes or 1))
    every = max(1, int(round(every_s * hz)))
    poses = np.array([robot.forward(q) for q, _ in path])
    ahead = int(round(HORIZON_S * hz))
    probe = geometry.probe_inputs(len(held[0]))
    out, probes, steps = [], [], []
    for k, (q, closed) in enumerate(path):
        i = progress.update(poses[k], closed)
        if i is None:
            break
        if k % every or goals[i].kind != "move":
            continue
        state = RobotState(q=q, dq=np.zeros_like(q), ee_pose=poses[k], gripper=0.0 if closed else wide, t=0.0)
        then = poses[k + 1:k + 1 + ahead] if k + ahead < len(path) else None  # a whole second of the path, or none
        m = measure(robot, controller, grounded, state, goals[i], names[i], held, limits, progress.symmetric(i),
                    then)
        if m is not None:
            tw = geometry.twists(robot, controller, grounded, state, probe)
            m.shape = geometry.shape(tw, WEIGHTS * needed(poses[k], goals[i], progress.symmetric(i)))
            out.append(m)
            probes.append(tw)
            steps.append(k // every)
    geometry.along([m.shape for m in out], probes, steps, probe, every / hz)
    return out


def grounded_for(grounding, scene, task: str):  # type: ignore[no-untyped-def]
    """The instruction the control space is conditioned on: the task's first held-out request, or one of its
    annotations where that request grounds elsewhere (a grounding failure is not the control space's)."""
    if grounding is None:
        return None
    for text in [*scene.requests(task)[:1], *scene.annotations(task)]:
        g = grounding.understand(text)
        if g.accepted and g.task == task:
            return g
    raise ConfigError(f"the model's bank grounds no phrasing of {task!r} to it")


def save_states(path: Path, episodes) -> None:  # type: ignore[no-untyped-def]
    """Every episode's joint positions and gripper (``q<i>``, ``closed<i>``, i its line in episodes.jsonl)."""
    arrays = {}
    for i, e in enumerate(episodes):
        arrays[f"q{i}"], arrays[f"closed{i}"] = e.q, e.closed
    np.savez_compressed(path, **arrays)


def study_worlds(folder: Path) -> dict[str, dict]:
    """The robot and scene config a study folder's worlds were built with (its ``--set``, as results.json keeps
    it: written before the report, so a study whose report failed says it too); none set: the defaults."""
    try:
        result = json.loads((folder / "results.json").read_text()) if (folder / "results.json").is_file() else {}
        worlds = (result.get("settings") if isinstance(result, dict) else None) or {}
        return {"robot": dict(worlds.get("robot") or {}), "scene": dict(worlds.get("scene") or {})}
    except (ValueError, TypeError, AttributeError) as exc:
        raise ConfigError(f"--study: {folder}/results.json cannot be read ({exc})") from None


def study_paths(folder: Path, method: str) -> list[tuple[str, int, list[tuple[np.ndarray, bool]]]]:
    """(task, layout seed, path) of every episode of ``method`` in a study folder."""
    if not (folder / "episodes.jsonl").is_file():
        raise ConfigError(f"--study: {folder} holds no study (no episodes.jsonl; `lila study --out` writes one)")
    states_file = folder / "states.npz"
    if not states_file.exists():
        raise ConfigError(f"--study: {folder} has no states.npz (written by `lila study --out` since this version)")
    try:
        episodes = [json.loads(line) for line in (folder / "episodes.jsonl").read_text().splitlines() if line]
        with np.load(states_file, allow_pickle=False) as data:
            out = [(e["task"], int(e["seed"]), list(zip(data[f"q{i}"].astype(float), data[f"closed{i}"].astype(bool))))
                   for i, e in enumerate(episodes) if e["method"] == method]
    except (ValueError, KeyError, TypeError, OSError, zipfile.BadZipFile) as exc:
        raise ConfigError(f"--study: {folder} cannot be read ({type(exc).__name__}: {exc})") from None
    if not out:
        labels = sorted({e["method"] for e in episodes})
        raise ConfigError(f"--study: no episodes of {method!r} in {folder} (methods: {', '.join(labels)})")
    return out


def demo_paths(folder: Path) -> tuple[dict, list[tuple[str, int, list[tuple[np.ndarray, bool]]]]]:
    """The scene config the demonstrations of a ``lila demos`` dataset were recorded with (their ``--set
    scene.…``, which lays out their seeds' tables) and (task, layout seed, path) of each: the real loop's states,
    through physics and the safety filter."""
    try:
        dataset = Dataset.load(folder)
    except LilaError as exc:
        raise ConfigError(f"--demos: {exc}") from None
    entries = json.loads((folder / "index.json").read_text())["demos"]
    settings = {json.dumps(e.get("recording", {}).get("scene", {}), sort_keys=True) for e in entries}
    if len(settings) > 1:
        raise ConfigError(f"--demos: {folder} mixes demonstrations recorded with different scene settings")
    out = []
    for demo, entry in zip(dataset.demos, entries):
        if "seed" not in entry:
            raise ConfigError(f"--demos: {folder} has demonstrations without a recorded seed (their layout is "
                              "unknown); record them with `lila demos`")
        closed = np.zeros(len(demo.q), dtype=bool)
        for i in demo.gripper:  # the steps where the gripper toggled
            closed[int(i):] = ~closed[int(i):]
        out.append((demo.task, int(entry["seed"]), list(zip(demo.q, closed))))
    return json.loads(settings.pop()), out


def inspect(robot, scene, controller, grounding, tasks: tuple[str, ...], hz: float, layouts: int = 3,  # type: ignore[no-untyped-def]
            study: list[tuple[str, int, list]] | None = None, every_s: float = EVERY_S,
            demos: list[tuple[str, int, list]] | None = None, desc: str = "inspect") -> dict:
    """{"expert": per task and phase along the expert's path (or "demos": along recorded demonstrations, when
    given), "study": the same at a study's states (when given)}, one state per ``every_s`` of each path;
    ``desc`` names the model in the progress."""
    controller.setup(robot)
    grounded = {t: grounded_for(grounding, scene, t) for t in tasks}
    if demos is None:
        jobs: list[tuple[str, str, int, list | None]] = [
            ("expert", t, LAYOUT_SEED + 1000 * n + scene.tasks.index(t), None) for t in tasks for n in range(layouts)]
    else:
        jobs = [("demos", t, seed, path) for t, seed, path in demos if t in tasks]
    jobs += [("study", t, seed, path) for t, seed, path in (study or []) if t in tasks]
    rows: dict[str, list[tuple[str, Measured]]] = {}
    shown = JobsProgress(len(jobs), desc, "path", log)
    for source, task, seed, path in jobs:
        if path is None:
            path = expert_path(robot, scene, task, seed, hz)
        for m in measure_path(robot, scene, controller, grounded[task], task, seed, path, hz, every_s):
            rows.setdefault(source, []).append((task, m))
        shown.update()
    shown.close()
    return {source: summarise(r) for source, r in rows.items()}


def picture(path: Path, result: dict, title: str) -> Path:
    """Per source, heatmaps of tasks × phases (and the task's states together): the median reach with the share
    of stuck states, and the median reversibility (−1: the opposite input undoes a motion)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sources = [s for s in ("expert", "demos", "study") if s in result]
    order = [*PHASES, "all"]
    fig, axes = plt.subplots(2, len(sources), figsize=(6.6 * len(sources), 7.0), squeeze=False)
    for k, source in enumerate(sources):
        tasks = list(result[source])
        cols = [p for p in order if any(p in result[source][t] for t in tasks)]
        for ax, key, scale, cmap, label in (
                (axes[0][k], "reach", (0, 1), "viridis", f"reach in {HORIZON_S:g} s (median)"),
                (axes[1][k], "reversibility", (-1, 1), "RdBu_r", "reversibility (median cosine of u and −u)")):
            grid = np.full((len(tasks), len(cols)), np.nan)
            for r, t in enumerate(tasks):
                for c, p in enumerate(cols):
                    cell = result[source][t].get(p)
                    if cell and cell.get(key) is not None and math.isfinite(cell[key]):
                        grid[r, c] = cell[key]
                        words = (f"{cell['reach']:.2f}\n{cell['stuck']:.0%} stuck" if key == "reach"
                                 else f"{cell[key]:+.2f}")
                        light = cell[key] > 0.45 if key == "reach" else abs(cell[key]) < 0.6
                        ax.text(c, r, words, ha="center", va="center", fontsize=7,
                                color="black" if light else "white")
            image = ax.imshow(grid, vmin=scale[0], vmax=scale[1], cmap=cmap, aspect="auto")
            ax.set_xticks(range(len(cols)), cols, fontsize=8)
            ax.set_yticks(range(len(tasks)), tasks, fontsize=8)
            ax.set_title(f"at {WHERE[source]}", fontsize=9)
            fig.colorbar(image, ax=ax, fraction=0.04, label=label)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def summary_rows(result: dict, source: str) -> tuple[list[str], list[list[str]]]:
    """A compact table of one source: a row per task, a column per phase, "reach (stuck share)"."""
    order = PHASES
    tasks = result.get(source, {})
    cols = [p for p in order if any(p in by for by in tasks.values())]
    rows = [[t, *(f"{by[p]['reach']:.2f} ({by[p]['stuck']:.0%})" if p in by else "–" for p in cols)]
            for t, by in tasks.items()]
    return ["task", *cols], rows


def _f(v: float | None, places: int = 2) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v:.{places}f}"


def text(result: dict) -> str:
    """The measurement as a table, one row per task and phase (``all``: the task's states together), then the
    stick's coverage of each task's training latents."""
    lines = []
    for source in (s for s in WHERE if s in result):
        lines.append(f"along {WHERE[source]}:" if source != "study" else f"at {WHERE[source]}:")
        lines.append(f"  {'task':18} {'phase':9} {'states':>6} {'reach':>6} {'stuck':>6} {'pos cm':>7} "
                     f"{'ang °':>6} {'σmin':>6} {'cond':>6} {'cover':>6} {'own':>5} {'rev':>6} {'cons':>5} "
                     f"{'scale':>5} {'align':>5} {'lin':>5} {'span':>5} {'even':>5} {'m/s':>5}")
        for task, by_phase in result[source].items():
            for phase, c in by_phase.items():
                lines.append(f"  {task:18} {phase:9} {c['states']:6d} {c['reach']:6.2f} {c['stuck']:6.0%} "
                             f"{c['position_cm']:7.1f} {c['angle_deg']:6.0f} {_f(c['sigma_min'], 3):>6} "
                             f"{_f(c['condition'], 1):>6} {_f(c['coverage']):>6} {_f(c.get('own')):>5} "
                             f"{_f(c.get('reversibility')):>6} {_f(c.get('consistency')):>5} "
                             f"{_f(c.get('scaling')):>5} {_f(c.get('alignment')):>5} {_f(c.get('linearity')):>5} "
                             f"{_f(c.get('span')):>5} {_f(c.get('evenness')):>5} {_f(c.get('speed')):>5}")
    if result.get("stick_coverage"):
        lines.append("stick coverage of the training latents: " + ", ".join(
            f"{t} {_f(v)}" for t, v in result["stick_coverage"].items()))
    elif "stick_coverage" in result:
        lines.append("stick coverage: not recorded (the model was trained before lila train wrote latent_support)")
    return "\n".join(lines)


def spread(results: dict[str, dict]) -> dict:
    """Over several models' measurements: per source, task and geometry number (and reach), the mean and the
    standard deviation of the models' medians over the task's states (``all``), and how many models had it."""
    out: dict = {}
    names = ("reach", *geometry.FIELDS)
    for source in WHERE:
        tasks = dict.fromkeys(t for r in results.values() for t in r.get(source, {}))
        for task in tasks:
            for name in names:
                xs = [r[source][task]["all"][name] for r in results.values()
                      if task in r.get(source, {}) and r[source][task]["all"].get(name) is not None]
                out.setdefault(source, {}).setdefault(task, {})[name] = (
                    {"mean": float(np.mean(xs)), "sd": float(np.std(xs, ddof=1)) if len(xs) > 1 else 0.0,
                     "models": len(xs)} if xs else None)
    covers = [r["stick_coverage"] for r in results.values() if r.get("stick_coverage")]
    for task in dict.fromkeys(t for c in covers for t in c):
        xs = [c[task] for c in covers if task in c]
        out.setdefault("stick_coverage", {})[task] = {"mean": float(np.mean(xs)), "models": len(xs),
                                                      "sd": float(np.std(xs, ddof=1)) if len(xs) > 1 else 0.0}
    return out


#: what ``rank`` scores a task by: each is near 1 when the control space is right (reversibility counts negated)
RANKED = ("reach", "reversibility", "consistency", "alignment", "linearity", "stick_coverage")


def rank(results: dict[str, dict], source: str) -> list[dict]:
    """Several models ranked by their control space along one source (docs/lila.md, "Choosing a model"): each
    task scores the mean of RANKED over its ``all`` row (−reversibility; the model's stick_coverage, 0 when not
    recorded), and a model scores its worst task, since a model must serve every task. Best first."""
    ranked = []
    for name, result in results.items():
        tasks = result.get(source) or {}
        scores = {}
        for task, rows in tasks.items():
            row = rows.get("all") or {}
            coverage = (result.get("stick_coverage") or {}).get(task, 0.0)
            values = [coverage if n == "stick_coverage" else row.get(n) for n in RANKED]
            values[1] = None if values[1] is None else -values[1]
            known = [v for v in values if v is not None]
            scores[task] = float(np.mean(known)) if known else 0.0
        worst = min(scores, key=scores.__getitem__) if scores else None
        ranked.append({"model": name, "score": scores[worst] if worst else 0.0, "worst_task": worst,
                       "tasks": scores})
    return sorted(ranked, key=lambda r: -r["score"])


def spread_text(out: dict) -> str:
    """The spread over models as a table: mean ± sd per task of each geometry number."""
    names = ("reach", *geometry.FIELDS)
    lines = []
    for source in (s for s in WHERE if s in out):
        lines.append(f"over the models, along {WHERE[source]} (mean ± sd of each model's median):")
        short = {"reversibility": "rev", "consistency": "cons", "alignment_turn_deg": "turn °", "linearity": "lin",
                 "alignment": "align"}
        lines.append(f"  {'task':18} " + " ".join(f"{short.get(n, n):>13}" for n in names))
        for task, by in out[source].items():
            lines.append(f"  {task:18} " + " ".join(
                f"{'-':>13}" if by[n] is None else f"{by[n]['mean']:6.2f} ± {by[n]['sd']:4.2f}" for n in names))
    if "stick_coverage" in out:
        lines.append("stick coverage: " + ", ".join(f"{t} {c['mean']:.2f} ± {c['sd']:.2f}"
                                                    for t, c in out["stick_coverage"].items()))
    return "\n".join(lines)


def ranking_text(ranked: list[dict]) -> str:
    return "ranked by the control space (worst task's score):\n" + "\n".join(
        f"  {k + 1}. {r['model']}  {r['score']:.3f} ({r['worst_task']})" for k, r in enumerate(ranked))
