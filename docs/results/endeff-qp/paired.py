"""Work script (not part of the project): each user's completion in two study folders, paired, and the two-sided
Wilcoxon signed-rank test between them (uncorrected; results.md applies Holm across its comparisons).

    .venv/bin/python docs/results/endeff-qp/paired.py STUDY_A STUDY_B
"""
import collections
import json
import sys
from pathlib import Path

import numpy as np
from scipy.stats import wilcoxon


def per_user(folder: str) -> dict[int, float]:
    done = collections.defaultdict(list)
    for line in Path(folder, "episodes.jsonl").read_text().splitlines():
        episode = json.loads(line)
        done[episode["user"]].append(bool(episode["subtasks"]["complete"]))
    return {user: float(np.mean(v)) for user, v in done.items()}


a, b = per_user(sys.argv[1]), per_user(sys.argv[2])
x, y = np.array([a[u] for u in sorted(a)]), np.array([b[u] for u in sorted(a)])
print("per user", [(round(p, 2), round(q, 2)) for p, q in zip(x, y)])
print(f"mean {x.mean():.2f} {y.mean():.2f}, wilcoxon p {wilcoxon(x, y).pvalue if np.any(x != y) else 1.0:.3f}")
