"""Work script (not part of the project): one study episode's tool path, beside a task's demonstrations.

Every 2 s of the episode: the tool's position, whether the hand is closed, the wrist joint, joint 4's distance to
its nearer limit, and how far (joint space) the posture is from the nearest posture of the demonstrations; then,
for the first demonstration, its own path every second; and over all of them how near the postures held with the
hand closed come to those passed with it open.

    .venv/bin/python docs/results/hand-state/trace_episode.py STUDY_OUT EPISODE DEMOS TASK

STUDY_OUT is a `lila study --out` folder (its states.npz), EPISODE the episode's line in episodes.jsonl (from 0),
DEMOS a `lila demos` folder holding demonstrations of TASK.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from lila_panda_bullet.kinematics import Q_MAX, Q_MIN, PandaKinematics

from lila_core.datasets import Dataset, gripper_closed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("study", type=Path)
    parser.add_argument("episode", type=int)
    parser.add_argument("demos", type=Path)
    parser.add_argument("task")
    args = parser.parse_args()
    kin = PandaKinematics()
    states = np.load(args.study / "states.npz")
    q, closed = states[f"q{args.episode}"], states[f"closed{args.episode}"]
    demos = [d for d in Dataset.load(args.demos).demos if d.task == args.task]
    postures = np.concatenate([d.q for d in demos])
    print(f"episode {args.episode}: t, tool (m), hand, wrist q7, joint 4 to its limit, nearest demonstrated posture")
    for i in range(0, len(q), 40):  # every 2 s at the loop's 20 Hz
        near = float(np.linalg.norm(postures - q[i], axis=1).min())
        margin = min(q[i][3] - Q_MIN[3], Q_MAX[3] - q[i][3])
        print(f"t={i / 20:4.0f} s tool {np.round(kin.pose(q[i])[:3], 3)} {'closed' if closed[i] else 'open  '} "
              f"q7 {q[i][6]:+.2f} j4 margin {margin:.2f} nearest demo {near:.2f} rad")
    demo = demos[0]
    hand = gripper_closed(demo.gripper, len(demo.q))
    print(f"\n{args.task} demonstration 0 ({len(demos)} in the folder), every second:")
    step = int(round(Dataset.load(args.demos).data_hz))
    for i in range(0, len(demo.q), step):
        print(f"t={i / step:4.0f} s tool {np.round(kin.pose(demo.q[i])[:3], 3)} {'closed' if hand[i] else 'open  '} "
              f"q7 {demo.q[i][6]:+.2f}")
    held = [gripper_closed(d.gripper, len(d.q)) > 0.5 for d in demos]
    shut = np.concatenate([d.q[h] for d, h in zip(demos, held)])
    empty = np.concatenate([d.q[~h] for d, h in zip(demos, held)])
    nearest = np.array([np.linalg.norm(empty - x, axis=1).min() for x in shut])
    print(f"\npostures held closed: {len(shut)}; their nearest open-hand posture: median {np.median(nearest):.3f} rad, "
          f"within 0.1 rad for {np.mean(nearest < 0.1):.0%}")


if __name__ == "__main__":
    main()
