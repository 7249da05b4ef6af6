"""Verdicts that hold across persons: one study under several operators (``lila study --persons``), each
comparison stated under each, and called robust only where it holds under all of them and for every model seed.

A comparison differs under a person when its paired test (report.wilcoxon_rows: each user's mean, Holm-corrected
within that person's study) gives p < 0.05; its direction is the sign of the mean difference. It holds across the
model seeds when, under every person, every pairing of a model of one method with a model of the other points
the same way as the pooled figure (a sign, without a test of its own). The oracle is no person: its row is a ceiling
on what each control space allows, and a finding that holds for people but not for it says so.
"""
from __future__ import annotations

import numpy as np

from .report import per_user, wilcoxon_rows

MEASURES = {"complete": lambda e: float(e.subtasks.get("complete", False)), "jerk_input": lambda e: e.jerk_input}


def _sign(x: float) -> int:
    return 0 if abs(x) < 1e-12 else (1 if x > 0 else -1)


def _seed_signs(episodes, ref: str, other: str, measure: str) -> list[int]:  # type: ignore[no-untyped-def]
    """The direction of (ref − other) for every pair of a model of each method (a method with one model: that one
    in every pair)."""
    key = MEASURES[measure]
    models = {label: sorted({e.model for e in episodes if e.method == label}) for label in (ref, other)}
    signs = []
    for i in models[ref]:
        for j in models[other]:
            mine = [e for e in episodes if (e.method, e.model) in ((ref, i), (other, j))]
            signs.append(_sign(float(np.mean(per_user(mine, ref, key) - per_user(mine, other, key)))))
    return signs


def rows(runs: dict[str, list], labels: list[str]) -> list[dict]:
    """Every comparison of the first method with each other one, under each person in ``runs`` (person -> its
    episodes), and whether it is robust."""
    tests = {person: {(t["against"], t["measure"]): t for t in wilcoxon_rows(episodes, labels)}
             for person, episodes in runs.items()}
    out = []
    for against in labels[1:]:
        for measure in MEASURES:
            under = {}
            for person, episodes in runs.items():
                t = tests[person][(against, measure)]
                sign = _sign(t["reference_mean"] - t["other_mean"])
                under[person] = {"reference_mean": t["reference_mean"], "other_mean": t["other_mean"],
                                 "p_holm": t["p_holm"], "differs": t["p_holm"] is not None and t["p_holm"] < 0.05,
                                 "direction": sign,
                                 "seeds_agree": all(s == sign for s in _seed_signs(episodes, labels[0], against,
                                                                                  measure))}
            directions = {u["direction"] for u in under.values()}
            robust = all(u["differs"] and u["seeds_agree"] for u in under.values()) and len(directions) == 1
            people = {p: u for p, u in under.items() if p != "oracle"}
            out.append({"reference": labels[0], "against": against, "measure": measure, "under": under,
                        "robust": robust,
                        "people_only": bool(people) and not robust
                        and len({u["direction"] for u in people.values()}) == 1
                        and all(u["differs"] and u["seeds_agree"] for u in people.values())})
    return out


def markdown(verdicts: list[dict], persons: list[str], command: str) -> str:
    def cell(u: dict) -> str:
        p = "–" if u["p_holm"] is None else f"{u['p_holm']:.3f}"
        way = {1: ">", -1: "<", 0: "="}[u["direction"]]
        seeds = "" if u["seeds_agree"] else ", seeds disagree"
        return f"{u['reference_mean']:.2f} {way} {u['other_mean']:.2f} (p {p}{seeds})"

    heads = [f"{p} (a ceiling)" if p == "oracle" else p for p in persons]
    lines = [f"# Verdicts across persons\n\n`{command}`\n",
             "Each comparison under each operator (paired Wilcoxon across users, Holm-corrected within that "
             "operator's study; each user's mean over the method's models). Robust: it differs (p < 0.05) the same "
             "way under every operator, and every pairing of the two methods' models points that way. "
             "The oracle is the privileged planner, "
             "not a person: a ceiling on what each control space allows.\n",
             "| comparison | measure | " + " | ".join(heads) + " | verdict |",
             "|" + " --- |" * (3 + len(persons))]
    for v in verdicts:
        verdict = ("robust" if v["robust"] else "holds for the persons, not under the ceiling" if v["people_only"]
                   else "not robust")
        lines.append(f"| {v['reference']} vs {v['against']} | {v['measure']} | "
                     + " | ".join(cell(v["under"][p]) for p in persons) + f" | {verdict} |")
    lines += ["", "Each operator's own report: " + ", ".join(f"[{p}]({p}/report.md)" for p in persons) + "."]
    return "\n".join(lines) + "\n"
