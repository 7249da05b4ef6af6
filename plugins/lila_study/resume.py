"""Reading a finished study back (``lila study --persons … --out DIR --resume``): a study under several persons
takes hours, and one that stopped part way should not run its finished persons again.

A folder holds a finished study when it has ``plan.json``, which a study writes last (after its results,
episodes, report and the report's wall time in ``timing.json``), and that plan is this one. A folder from before
``plan.json`` was written counts as finished when its report and the report's wall time are there, and is checked
on what its episodes and results show: the same operator, the same worlds (``--set``, results.json's
``settings``), and for every episode the same method, model, user, task, trial and seed.
"""
from __future__ import annotations

import json
import logging
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lila_core import ConfigError

from .study import Episode, Plan, episode_seed, trials

log = logging.getLogger("lila.study")

#: the Episode fields a JSON ``null`` stands for a float that was not finite (Episode.as_json)
_FLOATS = ("time_s", "jerk_input", "jerk_ee", "ldj_ee")


def plan_json(plan: Plan) -> dict:
    """What makes two studies the same study: every field of the plan, models by their folder."""
    return {"scene": plan.scene, "robot": plan.robot, "users": plan.users, "seed": plan.seed, "max_s": plan.max_s,
            "methods": [[m.label, m.controller, None if m.model is None else str(Path(m.model).resolve()), m.seed]
                        for m in plan.methods],
            "user_config": [[k, v] for k, v in plan.user_config], "tasks": list(plan.tasks),
            "protocol": plan.protocol,
            # only when given: a study with the worlds' defaults reads the same as before they could be set
            **({"robot_config": dict(plan.robot_config)} if plan.robot_config else {}),
            **({"scene_config": dict(plan.scene_config)} if plan.scene_config else {})}


def _episode(line: dict) -> Episode:
    fields: dict[str, Any] = {k: (math.nan if k in _FLOATS and v is None else v) for k, v in line.items()}
    return Episode(**fields, trajectory=np.zeros((0, 3)))


def settings(plan: Plan) -> dict | None:
    """A plan's ``--set`` as results.json keeps it (``settings``), None when its worlds are the defaults."""
    if not (plan.robot_config or plan.scene_config):
        return None
    return {"robot": dict(plan.robot_config), "scene": dict(plan.scene_config)}


def read_back(folder: Path, plan: Plan, scene_tasks: Sequence[str],
              operator: str) -> tuple[dict, dict, list[Episode]] | None:
    """The folder's (results, timing, episodes) when it holds this plan's finished study under ``operator``;
    None when it holds no finished study; a ConfigError when it holds another one (never silently mixed)."""
    files = [folder / name for name in ("results.json", "episodes.jsonl", "timing.json", "report.md")]
    if not all(f.is_file() for f in files):
        return None
    try:
        result, timing = json.loads(files[0].read_text()), json.loads(files[2].read_text())
        lines = [json.loads(line) for line in files[1].read_text().splitlines() if line.strip()]
        saved = json.loads((folder / "plan.json").read_text()) if (folder / "plan.json").is_file() else None
        if not (isinstance(result, dict) and isinstance(timing, dict) and all(isinstance(x, dict) for x in lines)
                and (saved is None or isinstance(saved, dict))):
            raise ValueError("not the JSON objects a study writes")
        episodes = [_episode(line) for line in lines]
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"--resume: {folder} holds a damaged study ({exc}); remove it to run it again") from None
    if saved is None and "with_report_s" not in timing:
        return None  # stopped before its report was done: run again
    if saved is not None and saved != (wanted_plan := plan_json(plan)):
        differ = sorted(k for k in {*saved, *wanted_plan} if saved.get(k) != wanted_plan.get(k))
        raise ConfigError(f"--resume: {folder} holds another study (its plan.json differs from this command's in: "
                          f"{', '.join(differ)})")
    if result.get("operator") != operator:
        raise ConfigError(f"--resume: {folder} was run under another operator ({result.get('operator')!r})")
    if saved is None and result.get("settings") != settings(plan):  # no plan.json: its results say its worlds
        raise ConfigError(f"--resume: {folder} holds a study on other worlds (--set: {result.get('settings')} "
                          f"there, {settings(plan)} here)")
    tasks = plan.tasks or tuple(scene_tasks)
    wanted = sorted((m.label, m.seed, user, tasks[t], k,
                     episode_seed(plan.seed, user, list(scene_tasks).index(tasks[t]), k))
                    for m in plan.methods for user, t, k in trials(plan))
    found = sorted((e.method, e.model, e.user, e.task, e.trial, e.seed) for e in episodes)
    if found != wanted:
        raise ConfigError(f"--resume: {folder} holds another study (its {len(found)} episodes are not this "
                          f"command's {len(wanted)}: methods, models, users, tasks and seeds)")
    log.info("%s: read back (%d episodes%s)", folder, len(episodes),
             "" if saved else "; no plan.json: checked on its episodes, operator and worlds")
    return result, timing, episodes
