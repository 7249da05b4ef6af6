"""The recipe table of results.md from this folder's `lila inspect --json` files: per task, the mean ± sd over the
three models of each recipe of the whole task's row, along the plain held-out demonstrations and along those
recorded with the expert's wander (beside the path).
Run: python3 docs/results/recipes/paper-tool-hand-wander/table.py"""
import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
TASKS = ["pick-banana", "pick-cereal", "pick-fruit-basket", "pour-cereal", "pour-coffee"]
RECIPES = {"plain": "paper-tool-hand", "wander": "paper-tool-hand-wander"}


def over_models(recipe: str, along: str, key: str, task: str, phase: str = "all") -> str:
    found = json.loads((HERE / f"inspect-{recipe}-along-{along}.json").read_text())["models"].values()
    values = [m["demos"][task][phase][key] for m in found]
    return f"{np.mean(values):.2f} ± {np.std(values, ddof=1):.2f}"


print("| task | recipe | reach, on the path | reach, beside it | stuck, beside | span, beside | evenness, beside "
      "| linearity, beside |")
print("| --- | --- | --- | --- | --- | --- | --- | --- |")
for task in TASKS:
    for recipe, name in RECIPES.items():
        cells = [over_models(recipe, "plain", "reach", task)] + [
            over_models(recipe, "wander", k, task) for k in ("reach", "stuck", "span", "evenness", "linearity")]
        print(f"| {task} | `{name}` | " + " | ".join(cells) + " |")
