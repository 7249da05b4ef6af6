"""Pictures for studies: end-effector trajectories per method, and each method's learned control space.

The control space is drawn as the paths the end effector takes when a single input is held from the start
state, one panel per method and one colour per instruction (Figure 2 of the paper); for planar robots the
decoded velocity field of the first input axis is drawn under them.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

os.environ.setdefault("MPLBACKEND", "Agg")

COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf"]


def _plt():  # type: ignore[no-untyped-def]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _goal_points(scene, task: str) -> np.ndarray:  # type: ignore[no-untyped-def]
    pts = [g.position[:2] for g in scene.subgoals(task) if g.kind == "move"]
    return np.asarray(pts) if pts else np.zeros((0, 2))


def trajectories(path: Path, episodes, scene) -> Path:  # type: ignore[no-untyped-def]
    plt = _plt()
    labels = list(dict.fromkeys(e.method for e in episodes))
    fig, axes = plt.subplots(1, len(labels), figsize=(4.2 * len(labels), 4.2), squeeze=False)
    # every panel on one scale (the same square of the table), so that methods compare by eye
    points = [e.trajectory[:, :2] for e in episodes] + [_goal_points(scene, task) for task in scene.tasks]
    every = np.concatenate([p for p in points if len(p)])
    centre, half = (every.min(0) + every.max(0)) / 2, float(np.max(np.ptp(every, axis=0))) / 2 + 0.03
    for ax, label in zip(axes[0], labels):
        for t, task in enumerate(scene.tasks):
            colour = COLOURS[t % len(COLOURS)]
            for e in (e for e in episodes if e.method == label and e.task == task):
                ax.plot(e.trajectory[:, 0], e.trajectory[:, 1], color=colour, alpha=0.6, lw=1.2)
                ax.plot(*e.trajectory[-1, :2], "o" if e.subtasks.get("complete") else "x", color=colour, ms=5)
            goals = _goal_points(scene, task)
            if len(goals):
                ax.plot(goals[-1, 0], goals[-1, 1], "*", color=colour, ms=14, mec="k", label=task)
        rate = np.mean([e.subtasks.get("complete", False) for e in episodes if e.method == label])
        ax.set_title(f"{label}: {rate:.0%} complete")
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle("End-effector trajectories of simulated users, from above (o: complete, x: not; "
                 "*: each task's drop point)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def control_space(path: Path, robot, scene, panels, control_hz: float, tasks: tuple[str, ...],  # type: ignore[no-untyped-def]
                  seconds: float = 3.0) -> Path:
    """``panels``: (label, controller, {task: Grounded or None}) per method; ``tasks``: the study's."""
    from lila_core import InputFrame, RobotState

    plt = _plt()
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 5.0), squeeze=False)
    start = robot.reset(0)
    dt = 1.0 / control_hz
    limits = robot.limits()
    for ax, (label, controller, grounded_by_task) in zip(axes[0], panels):
        controller.setup(robot)
        n_axes = controller.input_axes or 2
        holds = [tuple(s * (i == k) for i in range(n_axes)) for k in range(min(n_axes, 2)) for s in (1.0, -1.0)]
        conditioned = bool(controller.needs_language)
        for t, task in enumerate(tasks):
            goals = _goal_points(scene, task)
            if len(goals):
                ax.plot(goals[-1, 0], goals[-1, 1], "*", color=COLOURS[t % len(COLOURS)] if conditioned else "k",
                        ms=14, mec="k")
        for t, task in enumerate(tasks if conditioned else tasks[:1]):
            grounded = grounded_by_task.get(task) if conditioned else None
            name = task if conditioned else "any instruction"
            if robot.dof == 2:
                xs = np.linspace(-1.2, 1.2, 9)
                grid = [(x, y) for x in xs for y in xs]
                vel = []
                for x, y in grid:
                    st = RobotState(q=np.array([x, y]), dq=np.zeros(2), ee_pose=robot.forward(np.array([x, y])),
                                    gripper=start.gripper, t=0.0)
                    vel.append(controller.preview(st, InputFrame(axes=holds[0]), grounded).joint_velocity)
                g, v = np.asarray(grid), np.asarray(vel)
                ax.quiver(g[:, 0], g[:, 1], v[:, 0], v[:, 1], color=COLOURS[t % len(COLOURS)], alpha=0.25,
                          width=0.004)
            for h, hold in enumerate(holds):
                q = start.q.astype(float).copy()
                pts = [robot.forward(q)[:2]]
                for _ in range(int(seconds * control_hz)):
                    st = RobotState(q=q, dq=np.zeros_like(q), ee_pose=robot.forward(q), gripper=start.gripper, t=0.0)
                    v = controller.preview(st, InputFrame(axes=hold), grounded).joint_velocity
                    if v is None or not np.all(np.isfinite(v)):
                        break
                    q = np.clip(q + np.clip(v, -limits.dq_max, limits.dq_max) * dt, limits.q_min, limits.q_max)
                    pts.append(robot.forward(q)[:2])
                xy = np.asarray(pts)
                colour = COLOURS[(t if conditioned else h // 2) % len(COLOURS)]
                ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=2, ls=("-", "--", "-.", ":")[h % 4],
                        label=f"{name}: axis {h // 2 + 1} {'+' if h % 2 == 0 else '−'}")
        ax.set_title(label)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)" if robot.dof > 2 else "x")
        ax.set_ylabel("y (m)" if robot.dof > 2 else "y")
        ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, frameon=False)
    fig.suptitle("Learned control spaces from above: the tool's path while one input is held from the start "
                 "(*: each task's goal)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")  # the legends below the panels, whole
    plt.close(fig)
    return path
