"""`make models`' last step: each method's first-ranked candidate is what gets bundled, with its own data's
fingerprint and every candidate's ranking kept beside it."""
from __future__ import annotations

import json

import numpy as np
from lila_data.provenance import bundle, fingerprint, main
from lila_data.writer import DatasetWriter

from lila_core.datasets import Demo


def candidate(root, k: int) -> None:
    writer = DatasetWriter(root / f"seed-{k}" / "demos-lila", 20.0)
    q = np.full((5, 7), float(k))
    writer.add(Demo("pick-banana", q, ["put the banana in the basket"], style="paper"), seed=k)
    for method in ("lila", "nolang"):
        folder = root / f"seed-{k}" / method
        folder.mkdir(parents=True)
        (folder / "model.json").write_text(json.dumps({"arch": method, "seed": k}))


def test_the_first_ranked_candidate_of_each_method_is_bundled_with_its_own_data(tmp_path):
    for k in (0, 1):
        candidate(tmp_path, k)
    geometry = {}
    for method, best in (("lila", 1), ("nolang", 0)):
        ranking = [{"model": str(tmp_path / f"seed-{k}" / method), "score": s}
                   for k, s in ((best, 0.9), (1 - best, 0.5))]
        geometry[method] = tmp_path / f"geometry-{method}.json"
        geometry[method].write_text(json.dumps({"ranking": ranking}))
    models = tmp_path / "models"
    models.mkdir()
    il = DatasetWriter(tmp_path / "demos-il", 20.0)
    il.add(Demo("pick-banana", np.full((4, 7), 7.0), ["put the banana in the basket"], style="il"), seed=100)
    given = [str(geometry["lila"]), str(geometry["nolang"]), str(tmp_path / "demos-il")]
    assert main(["--bundle", str(models), *given]) == 0
    assert json.loads((models / "lila" / "model.json").read_text())["seed"] == 1
    assert json.loads((models / "nolang" / "model.json").read_text())["seed"] == 0
    made = json.loads((models / "provenance.json").read_text())
    assert made["demos-lila"]["q_sha256"] == fingerprint(np.full((5, 7), 1.0))
    assert made["demos-nolang"]["q_sha256"] == fingerprint(np.full((5, 7), 0.0))
    assert made["choice"]["lila"]["chosen"].endswith("seed-1/lila") and len(made["choice"]["lila"]["ranking"]) == 2
    assert made["demos-il"]["q_sha256"] == fingerprint(np.full((4, 7), 7.0))  # a dataset given by path: its name
    unranked = tmp_path / "one.json"
    unranked.write_text(json.dumps({"expert": {}}))
    try:
        bundle(models, [unranked], [])
    except SystemExit as exc:
        assert "no ranking" in str(exc)
    else:
        raise AssertionError("a geometry file without a ranking was accepted")
