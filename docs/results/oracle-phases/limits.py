"""A work script, not a command of the project: how near the Panda's joint limits a study's episodes went
(``lila study --out DIR`` writes the joint positions of every step, ``states.npz``), and how near them
demonstrations go (a ``lila demos`` folder, or the original release's folder of pickles).

    python limits.py study DIR [OUT]    # failed / completed episodes at the safety filter's margin (OUT: one JSON
                                        # line per episode: its task, completion, each joint's closest approach)
    python limits.py demos DIR          # share of states within 0.2 rad of a limit, per task
    python limits.py release DIR        # the same for the release's lila-demonstrations-mturk
"""
import collections
import glob
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[3]
sys.path[:0] = [str(ROOT / "robots"), str(ROOT / "plugins")]
from lila_panda_bullet.robot import Q_MAX, Q_MIN  # noqa: E402

AT = 0.13  # rad: within this of a limit is at the filter's margin (0.1 rad by default) or nearly
TASKS = ("pick-banana", "pick-fruit-basket", "pick-cereal", "pour-cereal", "pour-coffee")


def margin(q: np.ndarray) -> np.ndarray:
    """Each step's distance (rad) to the nearest joint limit."""
    return np.minimum(q - Q_MIN, Q_MAX - q).min(axis=1)


def study(folder: Path, out: Path | None = None) -> None:
    episodes = [json.loads(line) for line in (folder / "episodes.jsonl").read_text().splitlines() if line]
    states = np.load(folder / "states.npz")
    failed, done, tasks, joints, lines = [], [], collections.Counter(), collections.Counter(), []
    for i, e in enumerate(episodes):
        q = states[f"q{i}"].astype(float)
        at = margin(q) < AT
        (done if e["subtasks"]["complete"] else failed).append(float(at.mean()))
        if at.any() and not e["subtasks"]["complete"]:
            tasks[e["task"]] += 1
        for j in range(7):
            joints[(j + 1, "min")] += bool(((q[:, j] - Q_MIN[j]) < AT).any())
            joints[(j + 1, "max")] += bool(((Q_MAX[j] - q[:, j]) < AT).any())
        lines.append({"task": e["task"], "user": e["user"], "complete": bool(e["subtasks"]["complete"]),
                      "share_at_limit": round(float(at.mean()), 4),
                      "closest_to_min": np.round((q - Q_MIN).min(axis=0), 3).tolist(),
                      "closest_to_max": np.round((Q_MAX - q).min(axis=0), 3).tolist()})
    reached = [s for s in failed if s > 0]
    print(f"failed: {len(reached)} of {len(failed)} at a limit, for {np.mean(reached):.2f} of their time "
          f"(all failed: {np.mean(failed):.2f}); completed: {sum(s > 0 for s in done)} of {len(done)}")
    print("failed at a limit, by task:", dict(tasks))
    print("episodes at each joint's limit:", {k: v for k, v in joints.most_common() if v})
    if out is not None:
        out.write_text("".join(json.dumps(line) + "\n" for line in lines))


def shares(label: str, q_by_task: dict[str, np.ndarray]) -> None:
    for task, q in q_by_task.items():
        m = margin(q)
        joint = int(np.argmin(np.minimum(q - Q_MIN, Q_MAX - q).min(axis=0))) + 1
        print(f"{label} {task:18} within 0.2 rad of a limit: {np.mean(m < 0.2):.3f} of states, closest {m.min():.2f} "
              f"(joint {joint})")


if __name__ == "__main__":
    kind, where = sys.argv[1], Path(sys.argv[2])
    if kind == "study":
        study(where, Path(sys.argv[3]) if len(sys.argv) > 3 else None)
    elif kind == "demos":
        shares("demos", {t: np.concatenate([np.load(p)["q"] for p in sorted(glob.glob(str(where / f"{t}-*.npz")))])
                         for t in TASKS})
    else:
        from lila_data.release import _parse_demo, load_arrays_pickle

        shares("release", {t: np.concatenate([_parse_demo(d, t)[0] for d in
                                              load_arrays_pickle((where / f"{t}.pkl").read_bytes())])
                           for t in TASKS})
