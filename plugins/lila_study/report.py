"""A study's report: ``report.md`` and a self-contained ``report.html`` (pictures inlined) with the table of the
paper's quantitative figure, subtask success per method, time and smoothness plots, and paired Wilcoxon
signed-rank tests across users against the first method."""
from __future__ import annotations

import base64
import html
import math
from pathlib import Path
from typing import Any

import numpy as np

from .inspection import summary_rows
from .metrics import holm, rank_biserial
from .plots import _plt

WINDOW_S = 1.0  # jerk is averaged over windows of this length (stated in the report)
SPACE_NOTE = ("Per task and phase, the median reach: the share of the progress toward the task's next waypoint "
              "that a tool moving straight at a demonstration's pace makes in 1 s which some held stick input "
              "makes (1: all of it, 0: none); in brackets the share of states where it is below 0.2 (stuck: no "
              "held input makes a fifth of that progress). Measured kinematically from each state through the "
              "controller's own preview and the safety filter, against the scene's waypoints: a property of the "
              "control space, not of the operator.")


def per_user(episodes, method: str, key) -> np.ndarray:  # type: ignore[no-untyped-def]
    """One value per user: ``key(episode)`` averaged over the user's tasks (and over the method's models, each
    with the same episodes)."""
    users = sorted({e.user for e in episodes})
    return np.array([np.mean([key(e) for e in episodes if e.method == method and e.user == u]) for u in users])


def wilcoxon_rows(episodes, methods: list[str]) -> list[dict]:  # type: ignore[no-untyped-def]
    """Paired signed-rank tests across users, each method against the first, on completion and input jerk, with
    Holm's correction across all of them (``p_holm``) and the rank-biserial effect size (``effect``)."""
    from scipy.stats import wilcoxon

    rows: list[dict[str, Any]] = []
    ref = methods[0]
    for other in methods[1:]:
        for name, key in (("complete", lambda e: float(e.subtasks.get("complete", False))),
                          ("jerk_input", lambda e: e.jerk_input)):
            a, b = per_user(episodes, ref, key), per_user(episodes, other, key)
            if len(a) < 2 or np.allclose(a, b):
                p = None
            else:
                p = float(wilcoxon(a, b, zero_method="zsplit").pvalue)
            rows.append({"against": other, "measure": name, "reference_mean": float(np.mean(a)),
                         "other_mean": float(np.mean(b)), "users": int(len(a)), "p": p,
                         "effect": rank_biserial(a, b)})
    for row, corrected in zip(rows, holm([r["p"] for r in rows])):
        row["p_holm"] = corrected
        row["verdict"] = "no difference shown" if corrected is None or corrected >= 0.05 else "differs (p < 0.05)"
    return rows


def _bars(path: Path, result: dict, subtasks: tuple[str, ...]) -> Path:
    plt = _plt()
    methods = list(result["methods"])
    fig, ax = plt.subplots(figsize=(1.6 + 1.3 * len(subtasks) * max(1, len(methods)) / 2, 3.6))
    width = 0.8 / max(1, len(methods))
    for i, m in enumerate(methods):
        rates = [result["methods"][m]["subtasks"][s] for s in subtasks]
        ax.bar(np.arange(len(subtasks)) + i * width, rates, width, label=m)
    ax.set_xticks(np.arange(len(subtasks)) + width * (len(methods) - 1) / 2, subtasks)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate")
    ax.legend(fontsize=8)
    ax.set_title("Subtask success per method", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _time_jerk(path: Path, episodes, methods: list[str]) -> Path:  # type: ignore[no-untyped-def]
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    panels = (("time to complete (s; failures at the limit)", lambda e: e.time_s),
              (f"input jerk (mean over {WINDOW_S:g} s windows)", lambda e: e.jerk_input),
              ("end-effector log dimensionless jerk", lambda e: e.ldj_ee))
    for ax, (title, key) in zip(axes, panels):
        data = [[v for e in episodes if e.method == m and (v := key(e)) is not None and math.isfinite(v)]
                for m in methods]
        ax.boxplot([d if d else [np.nan] for d in data], tick_labels=methods)
        ax.set_title(title, fontsize=9)
        ax.tick_params(axis="x", labelsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _fmt(v, pct: bool = False) -> str:  # type: ignore[no-untyped-def]
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v:.0%}" if pct else f"{v:.2f}"


def write(out: Path, result: dict, episodes, subtasks: tuple[str, ...], command: str,  # type: ignore[no-untyped-def]
          overruns: int = 0, inspected: dict | None = None) -> tuple[Path, Path]:
    """report.md and report.html; ``inspected``: each latent-action method's control space (lila inspect)."""
    methods = list(result["methods"])
    pictures = [_bars(out / "subtasks.png", result, subtasks), _time_jerk(out / "time-jerk.png", episodes, methods)]
    for drawn in ("trajectories.png", "control-space.png"):  # drawn by the study before its report
        if (out / drawn).is_file():
            pictures.append(out / drawn)
    tests = wilcoxon_rows(episodes, methods) if len(methods) > 1 else []
    result["wilcoxon"] = tests
    head = ["method", *subtasks, "time (s)*", "jerk input", "jerk ee", "LDJ ee", "grounding failures", "episodes"]
    def rate(r: dict, s: str) -> str:  # completion with its 95 % interval
        ci = f" [{_fmt(r['complete_ci95'][0], True)}, {_fmt(r['complete_ci95'][1], True)}]" if s == "complete" else ""
        return _fmt(r["subtasks"][s], True) + ci

    rows = [[m, *(rate(r, s) for s in subtasks), _fmt(r["time_s"]), _fmt(r["jerk_input"]),
             _fmt(r["jerk_ee"]), _fmt(r.get("ldj_ee")), str(r.get("grounding_failures", 0)), str(r["episodes"])]
            for m, r in result["methods"].items()]
    trows = [[t["against"], t["measure"], _fmt(t["reference_mean"]), _fmt(t["other_mean"]), str(t["users"]),
              "–" if t["p"] is None else f"{t['p']:.3f}", "–" if t["p_holm"] is None else f"{t['p_holm']:.3f}",
              f"{t['effect']:+.2f}", t["verdict"]] for t in tests]
    thead = ["against " + methods[0], "measure", methods[0], "other", "users", "p (Wilcoxon)", "p (Holm)",
             "effect (rank-biserial)", "verdict"]
    notes = (f"*Time to complete over every episode, a failure counted at the time limit. "
             f"Jerk: the input's second derivative (a velocity command) and the end effector's third, averaged "
             f"over {WINDOW_S:g} s windows; LDJ: log dimensionless jerk of the end effector's speed profile "
             f"(closer to 0 is smoother). Success is scored against the task the user intended; completion with "
             f"its 95 % Wilson interval. Wilcoxon signed-rank tests pair users (each user's mean over tasks), "
             f"two-sided, Holm-corrected across every comparison; the effect is the matched-pairs rank-biserial "
             f"correlation (positive: {methods[0]} higher). 'No difference shown' is not 'the same'. Controller "
             f"steps of the episodes that took longer than a period (simulated time: counted, the command kept; "
             f"the practice's are not counted): {overruns} (timing.json).")

    def table(h, rs):  # type: ignore[no-untyped-def]
        return "\n".join(["| " + " | ".join(h) + " |", "|" + " --- |" * len(h)]
                         + ["| " + " | ".join(r) + " |" for r in rs])

    protocol = result.get("protocol") or {"name": "every-task", "what": "every task once"}
    operator = (f"**Operator: {result.get('operator', 'simulated person')}.** Protocol: {protocol['name']} "
                f"({protocol['what']}).")
    if worlds := result.get("settings"):  # --set: not the worlds' defaults
        operator += " Worlds set: " + ", ".join(f"{part}.{k}={v}" for part in ("robot", "scene")
                                               for k, v in worlds.get(part, {}).items()) + "."
    mhead = ["method", "model", "completion [95 %]", "of"]
    mrows = [[label, k, f"{_fmt(one['complete'], True)} [{_fmt(one['complete_ci95'][0], True)}, "
                        f"{_fmt(one['complete_ci95'][1], True)}]", one["model"]]
             for label, r in result["methods"].items() for k, one in (r.get("per_model") or {}).items()]
    md = [f"# Study report\n\n`{command}`\n", operator + "\n", table(head, rows), "", notes, ""]
    if mrows:
        md += ["## Each model of a method\n", "The table above pools a method's models; the paired tests use each "
               "user's mean over them. Each model on its own:\n", table(mhead, mrows), ""]
    if trows:
        md += ["## Paired tests across users\n", table(thead, trows), ""]
    md += [f"![{p.stem}]({p.name})\n" for p in pictures]
    spaces = []  # (heading, header, rows) per method and source
    for label, measured in (inspected or {}).items():
        for source, where in (("study", "at this study's states"), ("expert", "along the scripted expert's path")):
            if source in measured:
                spaces.append((f"{label}, {where}", *summary_rows(measured, source)))
    if spaces:
        md += ["## Control space (lila inspect)\n", SPACE_NOTE, ""]
        for heading, h, rs in spaces:
            md += [f"**{heading}**\n", table(h, rs), ""]
        md += [f"![inspect-{label}](inspect-{label}.png)\n" for label in inspected or {}]
    (out / "report.md").write_text("\n".join(md))

    def htable(h, rs):  # type: ignore[no-untyped-def]
        cells = "".join(f"<th>{html.escape(c)}</th>" for c in h)
        body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rs)
        return f"<table><tr>{cells}</tr>{body}</table>"

    imgs = "".join(f'<figure><img alt="{p.stem}" src="data:image/png;base64,'
                   f'{base64.b64encode(p.read_bytes()).decode()}"></figure>' for p in pictures)
    page = (f"<!doctype html><html lang=en><meta charset=utf-8><title>Study report</title><style>body{{font-family:"
            f"sans-serif;max-width:60em;margin:2em auto}}table{{border-collapse:collapse}}td,th{{border:1px solid "
            f"#999;padding:.3em .6em}}img{{max-width:100%}}</style><h1>Study report</h1><p><code>"
            f"{html.escape(command)}</code></p><p>{html.escape(operator.replace('**', ''))}</p>"
            f"{htable(head, rows)}<p>{html.escape(notes)}</p>"
            + (f"<h2>Each model of a method</h2>{htable(mhead, mrows)}" if mrows else "")
            + (f"<h2>Paired tests across users</h2>{htable(thead, trows)}" if trows else "") + imgs
            + (f"<h2>Control space (lila inspect)</h2><p>{html.escape(SPACE_NOTE)}</p>"
               + "".join(f"<h3>{html.escape(heading)}</h3>{htable(h, rs)}" for heading, h, rs in spaces)
               + "".join(f'<figure><img alt="inspect-{html.escape(label)}" src="data:image/png;base64,'
                         f'{base64.b64encode((out / f"inspect-{label}.png").read_bytes()).decode()}"></figure>'
                         for label in inspected or {}) if spaces else "") + "</html>")
    (out / "report.html").write_text(page)
    return out / "report.md", out / "report.html"
