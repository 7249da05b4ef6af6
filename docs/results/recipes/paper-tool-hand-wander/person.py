"""Work script (not part of the project): the practised person's two 5-user studies of this folder's six models
(person-episodes-seed0.jsonl, person-episodes-seed1.jsonl: `lila study --seed 0` and `--seed 1`, other users and
layouts), per recipe and per model beside each model's span beside the path (the picks' mean), per task, and per
user paired (Wilcoxon signed-rank, two-sided, uncorrected).

    .venv/bin/python docs/results/recipes/paper-tool-hand-wander/person.py
"""
import collections
import json
from pathlib import Path

import numpy as np
from scipy.stats import wilcoxon

HERE = Path(__file__).resolve().parent
PICKS = ("pick-banana", "pick-cereal", "pick-fruit-basket")
SUBTASKS = ("reach", "grasp", "bring", "complete")
RECIPES = ("plain", "wander")

episodes = []
for seed in (0, 1):
    for line in (HERE / f"person-episodes-seed{seed}.jsonl").read_text().splitlines():
        episode = json.loads(line)
        episode["who"] = (seed, episode["user"])  # a user of one study, never the same person as the other's
        episodes.append(episode)
for recipe in RECIPES:
    mine = [e for e in episodes if e["method"] == recipe]
    rates = {s: np.mean([e["subtasks"][s] for e in mine]) for s in SUBTASKS}
    print(f"{recipe}: {len(mine)} episodes, " + ", ".join(f"{s} {v:.0%}" for s, v in rates.items()))
    models = json.loads((HERE / f"inspect-{recipe}-along-wander.json").read_text())["models"]
    for k, (name, geometry) in enumerate(models.items()):
        span = np.mean([geometry["demos"][t]["all"]["span"] for t in PICKS])
        e = [x for x in mine if x["model"] == k]
        print(f"  model {k} ({name}): span beside the path {span:.2f}; grasp "
              f"{np.mean([x['subtasks']['grasp'] for x in e]):.0%}, complete "
              f"{np.mean([x['subtasks']['complete'] for x in e]):.0%} of {len(e)}")
    counts = collections.defaultdict(collections.Counter)
    for e in mine:
        counts[e["task"]].update(s for s in SUBTASKS if e["subtasks"][s])
    print("  of", len(mine) // 5, "per task:", {t: dict(c) for t, c in sorted(counts.items())})
users = sorted({e["who"] for e in episodes})
for s in SUBTASKS[1:]:
    pairs = np.array([[np.mean([e["subtasks"][s] for e in episodes if e["who"] == u and e["method"] == r])
                       for r in RECIPES] for u in users])
    p = wilcoxon(pairs[:, 0], pairs[:, 1]).pvalue if np.any(pairs[:, 0] != pairs[:, 1]) else 1.0
    print(f"{s} per user, plain against wander: {pairs[:, 0].mean():.2f} against {pairs[:, 1].mean():.2f} "
          f"({len(users)} users), p = {p:.3f}")
